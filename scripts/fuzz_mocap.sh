#!/usr/bin/env bash
# Short, reproducible fuzz run of the mocap decoder fuzz targets (scripts/fuzz).
#
#   scripts/fuzz_mocap.sh [SECONDS]     (default 60 seconds per target)
#
# With cargo-fuzz and a nightly toolchain each target (mocap_vrpn_stream,
# mocap_vrpn_datagram, mocap_natnet_datagram, mocap_qualisys_packet) runs SECONDS under
# libFuzzer with a fixed seed, writing new inputs to a scratch corpus so the repository is
# unchanged; crashes land in scripts/fuzz/artifacts/. Without them (or with FUZZ_FALLBACK=1)
# it runs the same bodies (flockd::mocap::fuzz_bodies) as property tests:
# tests/it/mocap_fuzz_bodies.rs, with PROPTEST_CASES scaled by SECONDS.
set -euo pipefail

seconds="${1:-60}"
case "$seconds" in
  '' | *[!0-9]*) echo "usage: $0 [SECONDS]" >&2; exit 2 ;;
esac
root="$(cd "$(dirname "$0")/.." && pwd)"
fuzz_dir="$root/scripts/fuzz"
targets=(mocap_vrpn_stream mocap_vrpn_datagram mocap_natnet_datagram mocap_qualisys_packet)

if [ "${FUZZ_FALLBACK:-0}" != 1 ] &&
  cargo +nightly --version >/dev/null 2>&1 &&
  cargo +nightly fuzz --version >/dev/null 2>&1; then
  scratch="$(mktemp -d)"
  trap 'rm -rf "$scratch"' EXIT
  cd "$root"
  for t in "${targets[@]}"; do
    mkdir -p "$scratch/$t"
    echo "== $t ($seconds s)"
    # No sanitizer: the decoders are safe Rust; libFuzzer's coverage guidance is the point.
    cargo +nightly fuzz run --fuzz-dir "$fuzz_dir" -s none "$t" "$scratch/$t" -- \
      -seed=1 -max_total_time="$seconds"
  done
else
  echo "cargo-fuzz/nightly not available: running the fuzz bodies as property tests" >&2
  cd "$root"
  PROPTEST_CASES=$((seconds * 50)) cargo test -p flockd --test it mocap_fuzz_bodies::
fi
