#!/usr/bin/env python3
"""Flock metrics of one swarm from the recordings of all its stations.

    python3 scripts/swarm_metrics.py s1.mcap s2.mcap s3.mcap s4.mcap
    python3 scripts/swarm_metrics.py all.mcap

Each station records the mocap frames of its own drones (`/mocap/frames`, log times on the
wall clock), so the swarm is the union of the recordings: frames are put in 0.1 s bins
(each drone's last position in a bin), velocities are the differences of consecutive bins,
and the flock window is every bin in which every drone is above `--airborne-m` (default
0.8 m). Prints one JSON object: drones, flock window (s), over the window the mean d_nn
(mean nearest-neighbour distance), mean order (‖Σv‖ / Σ‖v‖), the smallest pairwise
distance d_min, and over the whole run the pairs ever closer than 0.2 m (collisions). The
same script reads one recording of the whole swarm, so both are measured alike. Per
recording it also gives the p50 and p99 of the planner's step time (`plan_step_ms` of
`/flock/metrics`, one sample per planning period).
"""
import argparse
import json
import sys

import numpy as np
from mcap.reader import make_reader
from scipy.spatial import cKDTree

BIN_S = 0.1
COLLISION_M = 0.2


def frames(path):
    """(log time s, {"bodies": [{"name", "position"}, ...]}) of every recorded mocap frame:
    protobuf `flockd.MocapFrame` (formats 3 and 4, decoded with its recorded descriptor by
    PyPI `mcap-protobuf-support`; format 4 writes float32 positions as `position_f32`) or
    JSON (formats 1 and 2)."""
    decoders = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=["/mocap/frames"]):
            t = message.log_time * 1e-9
            if channel.message_encoding == "protobuf":
                if channel.id not in decoders:
                    from mcap_protobuf.decoder import DecoderFactory

                    decoders[channel.id] = DecoderFactory().decoder_for("protobuf", schema)
                frame = decoders[channel.id](message.data)
                yield t, {
                    "bodies": [
                        {"name": b.name, "position": list(b.position) or list(b.position_f32)}
                        for b in frame.bodies
                    ]
                }
            else:
                yield t, json.loads(message.data)


def plan_step_percentiles(path):
    """p50 and p99 (nearest rank below) of `/flock/metrics`' plan_step_ms, or None."""
    with open(path, "rb") as f:
        steps = sorted(
            json.loads(message.data)["plan_step_ms"]
            for _, _, message in make_reader(f).iter_messages(topics=["/flock/metrics"])
        )
    if not steps:
        return None
    n = len(steps)
    return {"recording": path, "periods": n, "p50": round(steps[n // 2], 1),
            "p99": round(steps[min(n - 1, int(n * 0.99))], 1)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+")
    parser.add_argument("--airborne-m", type=float, default=0.8)
    args = parser.parse_args()

    bins = {}
    for path in args.recordings:
        for t, frame in frames(path):
            b = bins.setdefault(int(t / BIN_S), {})
            for body in frame["bodies"]:
                b[body["name"]] = body["position"]
    if not bins:
        sys.exit("no /mocap/frames in the recordings")
    names = sorted({n for b in bins.values() for n in b})
    index = {n: i for i, n in enumerate(names)}
    keys = sorted(bins)
    full = []  # (bin, positions) for bins that see every drone
    for k in keys:
        if len(bins[k]) == len(names):
            p = np.zeros((len(names), 3))
            for n, pos in bins[k].items():
                p[index[n]] = pos
            full.append((k, p))

    collided = set()
    window = []
    for (k0, p0), (k1, p1) in zip(full, full[1:]):
        tree = cKDTree(p1)
        for i, j in tree.query_pairs(COLLISION_M):
            collided.add((names[i], names[j]))
        if k1 - k0 != 1 or not (p1[:, 2] > args.airborne_m).all():
            continue
        d, _ = tree.query(p1, k=2)
        v = (p1 - p0) / BIN_S
        speed = np.linalg.norm(v, axis=1).sum()
        order = float(np.linalg.norm(v.sum(axis=0)) / speed) if speed > 0 else 0.0
        window.append((float(d[:, 1].mean()), float(d[:, 1].min()), order))

    out = {
        "drones": len(names),
        "recordings": len(args.recordings),
        "flock_window_s": round(len(window) * BIN_S, 1),
        "collisions": len(collided),
    }
    if window:
        out["d_nn_mean_m"] = round(float(np.mean([w[0] for w in window])), 3)
        out["d_min_m"] = round(min(w[1] for w in window), 3)
        out["order_mean"] = round(float(np.mean([w[2] for w in window])), 3)
    out["plan_step_ms"] = [p for p in map(plan_step_percentiles, args.recordings) if p]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
