#!/usr/bin/env python3
"""Write a flockd config for N simulated Crazyflies on a 1 m grid, 25 per simulated radio.

    python3 scripts/grid_swarm_config.py N > swarm.toml
    python3 scripts/grid_swarm_config.py N --stations S --out-dir DIR [--swarm NAME]

MFA flocking (flockd preset, k = 5) in the plane at 1 m, setpoints at 20 Hz, poses at
30 Hz, 20 s of flocking, the geofence 10 m around the grid. Used for the loop-timing table
of the README (1000 drones).

With --stations the same swarm is split into S station configs DIR/s1.toml … DIR/sS.toml
(contiguous blocks of drones, as equal as possible; each with its own simulated radios and
the `[swarm]` table naming every station, and the seed 7 + i, so the stations find each other as loopback Zenoh
peers on ports 7447 + i), plus DIR/all.toml, the whole swarm in one station.
"""
import argparse
import math
import os


def header(n, radios, description, seed):
    side = math.ceil(math.sqrt(n))
    half = side / 2 + 13
    out = [f'description = "{description}"\n']
    for r in radios:
        out.append(
            f'[[radios]]\nname = "radio{r}"\nuri = "sim://{r}"\nbudget_packets_per_s = 1300.0\n'
        )
    out.append(
        "[flocking]\ncontroller = \"mfa\"\npreset = \"flockd\"\nk = 5\ndims = 2\n\n"
        "[mocap]\nkind = \"sim\"\nrate_hz = 100.0\n\n"
        "[rates]\nplanning_hz = 5.0\nsetpoint_hz = 20.0\npose_hz = 30.0\n\n"
        "[flight]\nheight_m = 1.0\nmission_duration_s = 20.0\n\n"
        f"[geofence]\nmin = [{-half}, {-half}, 0.0]\nmax = [{half}, {half}, 2.5]\n\n"
        f"[sim]\nseed = {seed}\n"
    )
    return out


def drone(i, n):
    """The i-th drone of an n-drone grid: its table, its radio."""
    per_radio = 25
    side = math.ceil(math.sqrt(n))
    radio, address = i // per_radio, i % per_radio + 1
    x, y = i % side - side / 2 + 0.5, i // side - side / 2 + 0.5
    table = (
        f'[[drones]]\nname = "cf{i + 1}"\nuri = "sim://{radio}/E7E7E7E7{address:02X}"\n'
        f"initial_position = [{x}, {y}, 0.0]\n"
    )
    return table, radio


def config(n, indices, description, swarm=None, seed=7):
    """The config flying drones `indices` of the n-drone grid."""
    drones = [drone(i, n) for i in indices]
    radios = sorted({radio for _, radio in drones})
    out = header(n, radios, description, seed)
    if swarm is not None:
        out.append(swarm)
    out.extend(table for table, _ in drones)
    return "\n".join(out) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("n", type=int, help="drones")
    parser.add_argument("--stations", type=int, help="split into this many station configs")
    parser.add_argument("--out-dir", help="where the station configs go (with --stations)")
    parser.add_argument("--swarm", default="grid", help="the swarm's name (with --stations)")
    args = parser.parse_args()
    n = args.n
    if args.stations is None:
        print(config(n, range(n), f"{n} simulated Crazyflies on a 1 m grid"), end="")
        return
    if not args.out_dir or not 1 <= args.stations <= n:
        parser.error("--stations S needs --out-dir and 1 <= S <= N")
    os.makedirs(args.out_dir, exist_ok=True)
    names = [f"s{i + 1}" for i in range(args.stations)]
    start = 0
    for i, name in enumerate(names):
        count = n // args.stations + (1 if i < n % args.stations else 0)
        swarm = (
            f'[swarm]\nname = "{args.swarm}"\nstation = "{name}"\n'
            f"stations = {names!r}\n".replace("'", '"')
        )
        text = config(
            n,
            range(start, start + count),
            f"station {name} of {n} simulated Crazyflies on a 1 m grid",
            swarm,
            seed=7 + i,
        )
        start += count
        with open(os.path.join(args.out_dir, f"{name}.toml"), "w") as f:
            f.write(text)
    with open(os.path.join(args.out_dir, "all.toml"), "w") as f:
        f.write(config(n, range(n), f"{n} simulated Crazyflies on a 1 m grid"))


if __name__ == "__main__":
    main()
