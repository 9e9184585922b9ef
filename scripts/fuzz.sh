#!/usr/bin/env bash
# Short, reproducible fuzz run of every firmware_protocol fuzz target.
#
#   scripts/fuzz.sh [SECONDS]     (default 60 seconds per target)
#
# With cargo-fuzz and a nightly toolchain (`cargo install cargo-fuzz`, `rustup toolchain
# install nightly`) each target listed by `cargo fuzz list` runs for SECONDS under
# libFuzzer with a fixed seed, reading the committed seed corpus
# (firmware_protocol/fuzz/corpus/<target>) and writing new inputs to a scratch directory,
# so the repository is left unchanged. Crashes land in firmware_protocol/fuzz/artifacts/.
#
# Without them (or with FUZZ_FALLBACK=1) it runs the same target bodies through the normal
# test modules tests/it/wire_fuzz_bodies.rs and tests/it/link_fuzz_bodies.rs over the
# corpus, every single-byte mutation of it, and random inputs; the number of random
# cases scales with SECONDS and the seed is fixed.
set -euo pipefail

seconds="${1:-60}"
case "$seconds" in
  '' | *[!0-9]*) echo "usage: $0 [SECONDS]" >&2; exit 2 ;;
esac
root="$(cd "$(dirname "$0")/.." && pwd)"
fuzz_dir="$root/firmware_protocol/fuzz"
seed=1

have_cargo_fuzz() {
  [ "${FUZZ_FALLBACK:-0}" != 1 ] &&
    cargo +nightly --version >/dev/null 2>&1 &&
    cargo +nightly fuzz --version >/dev/null 2>&1
}

if have_cargo_fuzz; then
  scratch="$(mktemp -d)"
  trap 'rm -rf "$scratch"' EXIT
  cd "$fuzz_dir"
  targets="$(cargo +nightly fuzz list)"
  for t in $targets; do
    mkdir -p "$scratch/$t" "corpus/$t"
    echo "== fuzz $t for ${seconds}s (seed $seed)"
    # No sanitizer: the crate forbids unsafe code; cargo-fuzz still enables debug
    # assertions and overflow checks, which is what can fire here.
    cargo +nightly fuzz run --sanitizer none "$t" "$scratch/$t" "corpus/$t" -- \
      -max_total_time="$seconds" -seed="$seed" -print_final_stats=1
  done
  echo "all fuzz targets ran ${seconds}s each without a crash:" $targets
else
  echo "cargo-fuzz/nightly not available (or FUZZ_FALLBACK=1): running the fuzz bodies as tests" >&2
  # Measured: ~60k random cases/s per property in the debug test profile, six properties
  # for four targets, so this takes roughly SECONDS per target.
  cases=$((seconds * 40000))
  cd "$root"
  PROPTEST_CASES="$cases" PROPTEST_RNG_SEED="$seed" \
    cargo test -p firmware_protocol --test it -- wire_fuzz_bodies:: link_fuzz_bodies::
fi
