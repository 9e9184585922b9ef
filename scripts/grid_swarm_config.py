#!/usr/bin/env python3
"""Write a flockd config for N simulated Crazyflies on a 1 m grid, 25 per simulated radio.

    python3 scripts/grid_swarm_config.py N > swarm.toml

MFA flocking (flockd preset, k = 5) in the plane at 1 m, setpoints at 20 Hz, poses at
30 Hz, 20 s of flocking, the geofence 10 m around the grid. Used for the loop-timing table
of the README (1000 drones).
"""
import math
import sys


def main() -> None:
    n = int(sys.argv[1])
    per_radio = 25
    side = math.ceil(math.sqrt(n))
    half = side / 2 + 13
    out = [f'description = "{n} simulated Crazyflies on a 1 m grid"\n']
    for r in range(math.ceil(n / per_radio)):
        out.append(
            f'[[radios]]\nname = "radio{r}"\nuri = "sim://{r}"\nbudget_packets_per_s = 1300.0\n'
        )
    out.append(
        "[flocking]\ncontroller = \"mfa\"\npreset = \"flockd\"\nk = 5\ndims = 2\n\n"
        "[mocap]\nkind = \"sim\"\nrate_hz = 100.0\n\n"
        "[rates]\nplanning_hz = 5.0\nsetpoint_hz = 20.0\npose_hz = 30.0\n\n"
        "[flight]\nheight_m = 1.0\nmission_duration_s = 20.0\n\n"
        f"[geofence]\nmin = [{-half}, {-half}, 0.0]\nmax = [{half}, {half}, 2.5]\n\n"
        "[sim]\nseed = 7\n"
    )
    for i in range(n):
        radio, address = i // per_radio, i % per_radio + 1
        x, y = i % side - side / 2 + 0.5, i // side - side / 2 + 0.5
        out.append(
            f'[[drones]]\nname = "cf{i + 1}"\nuri = "sim://{radio}/E7E7E7E7{address:02X}"\n'
            f"initial_position = [{x}, {y}, 0.0]\n"
        )
    print("\n".join(out))


if __name__ == "__main__":
    main()
