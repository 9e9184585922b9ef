#!/usr/bin/env bash
# The flocking benchmark: every controller on {10, 50, 200} robots × {2D, 3D} × seeds 0–2,
# with a fixed roost and with a migrating one. Writes suite.md and suite.json into
# OUT/fixed and OUT/migrating (OUT defaults to flock-suite). Needs a release build
# (cargo build --release). About 9 + 7 minutes on the project's shared 2-core machine.
set -euo pipefail
out="${1:-flock-suite}"
flockd="${FLOCKD:-target/release/flockd}"
common=(--suite --suite-robots 10,50,200 --suite-durations 60,60,120 --suite-seeds 3)
"$flockd" flock "${common[@]}" \
    --controllers mfa:flockd,mfa:released,vicsek,olfati_saber,boids --out "$out/fixed"
# Vicsek has no roost term, so it is left out of the migrating runs.
"$flockd" flock "${common[@]}" --migrate 0.3,0.1 \
    --controllers mfa:flockd,mfa:released,olfati_saber,boids --out "$out/migrating"
