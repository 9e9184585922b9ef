#!/usr/bin/env bash
# Safety campaign (a benchmark, not a test): FLIGHTS seeded `flockd sim` flights of
# configs/sim_50.toml with mixed faults, and what became of every drone.
#
#   scripts/safety_campaign.sh [FLIGHTS] [DURATION_S]      (defaults: 20 flights, 30 s)
#
# Each flight (seed k = 1..FLIGHTS) adds failure drills to the config ([[sim.faults]]):
# 20 % packet loss on both radios for the whole flight, 5 cm of mocap noise on every body
# ([mocap] position_noise_m), 1–3 s mocap dropouts on four random drones, two permanent mocap outages, and one
# permanent link cut, all drawn from the seed. It prints one line per flight and a total:
# collisions (< 0.2 m), minimum separation, drones ended on the ground with motors off,
# drones ended airborne, failsafes by kind (first cause per drone), the station's outcomes
# and the exit status of `flockd sim`.
# Target: 0 collisions, every drone on the ground with motors off at the end.
# Flights run one after another, each planner on RAYON_NUM_THREADS threads (1 unless set), so
# the campaign keeps one core busy; the results do not depend on the thread count.
set -euo pipefail
cd "$(dirname "$0")/.."
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
flights=${1:-20}
duration=${2:-30}
cargo build --release --quiet
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -n "${KEEP:-}" ] && trap - EXIT && echo "work dir: $work"
for seed in $(seq 1 "$flights"); do
  python3 - "$seed" "$duration" > "$work/flight_$seed.toml" <<'PY'
import random, re, sys
seed, duration = int(sys.argv[1]), float(sys.argv[2])
text = open("configs/sim_50.toml").read()
text = re.sub(r"(?m)^seed = \d+$", f"seed = {seed}", text, count=1)
# 5 cm of mocap noise, in the mocap's own settings (the tracker is told the same figure).
text = text.replace("[mocap]\n", "[mocap]\nposition_noise_m = 0.05\n", 1)
rng = random.Random(seed)
names = re.findall(r'(?m)^name = "(cf\d+)"$', text)
takeoff = 12.0  # connect, configure, arm and take off come first
picked = rng.sample(names, 7)
out = [text]
def drill(**kv):
    out.append("\n[[sim.faults]]\n" + "".join(
        f'{k} = "{v}"\n' if isinstance(v, str) else f"{k} = {v}\n" for k, v in kv.items()))
for radio in ("radio0", "radio1"):
    drill(kind="loss_burst", radio=radio, from_s=0.0, until_s=1e5, probability=0.2)
for name in picked[:4]:
    start = takeoff + rng.uniform(0.0, duration)
    drill(kind="mocap_outage", drone=name, from_s=round(start, 2),
          until_s=round(start + rng.uniform(1.0, 3.0), 2))
for name in picked[4:6]:
    drill(kind="mocap_outage", drone=name, from_s=round(takeoff + rng.uniform(0.0, duration), 2))
drill(kind="link_cut", drone=picked[6], from_s=round(takeoff + rng.uniform(0.0, duration), 2))
print("".join(out))
PY
  set +e
  target/release/flockd sim "$work/flight_$seed.toml" --duration "$duration" --no-record \
    --report "$work/report_$seed.json" > "$work/out_$seed.txt" 2>&1
  echo $? > "$work/status_$seed"
  set -e
done
python3 - "$work" "$flights" <<'PY'
import collections, json, os, sys
work, flights = sys.argv[1], int(sys.argv[2])
total = collections.Counter()
kinds_total = collections.Counter()
min_sep = float("inf")
print(f"{'seed':>4} {'exit':>4} {'collisions':>10} {'min sep m':>9} {'ground+off':>10} {'airborne':>8}  failsafes")
for seed in range(1, flights + 1):
    path = os.path.join(work, f"report_{seed}.json")
    status = open(os.path.join(work, f"status_{seed}")).read().strip()
    if not os.path.exists(path):
        print(f"{seed:>4} {status:>4}  no report: " + open(os.path.join(work, f"out_{seed}.txt")).read().strip()[-200:])
        total["failed_runs"] += 1
        continue
    r = json.load(open(path))
    drones = r["per_drone"]
    off = sum(1 for d in drones if d["landed"] and d["motors_off"])
    airborne = sum(1 for d in drones if d["final_position"][2] > 0.1)
    kinds = collections.Counter(str(d["failsafe"]) for d in drones if d.get("failsafe"))
    outcomes = {k: v for k, v in r["outcomes"].items() if v}
    kinds_total.update(kinds)
    total["collisions"] += r["collisions"]
    total["ground_off"] += off
    total["drones"] += len(drones)
    total["airborne"] += airborne
    total["nonzero_exit"] += status != "0"
    min_sep = min(min_sep, r["min_separation_m"])
    ks = ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())) or "-"
    print(f"{seed:>4} {status:>4} {r['collisions']:>10} {r['min_separation_m']:>9.3f} {off:>6}/{len(drones):<3} {airborne:>8}  {ks}; outcomes {outcomes}")
ks = ", ".join(f"{k} {n}" for k, n in sorted(kinds_total.items())) or "-"
print(f"total: {flights} flights, {total['collisions']} collisions, min separation {min_sep:.3f} m, "
      f"{total['ground_off']}/{total['drones']} drones on the ground with motors off, "
      f"{total['airborne']} airborne at the end, {total['nonzero_exit']} non-zero exits, "
      f"{total['failed_runs']} runs without a report; failsafes (drones): {ks}")
PY
