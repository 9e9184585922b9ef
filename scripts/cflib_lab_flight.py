#!/usr/bin/env python3
"""Fly one simulated Crazyflie of `flockd lab` with cflib's own API, over UDP.

Usage: cflib_lab_flight.py URI [--start X Y] [--report FILE.json]

With cflib's SyncCrazyflie on URI (e.g. udp://127.0.0.1:19850) it connects (platform
and link services, log and param TOCs, memories, every param value), sets a param and
reads it back from the drone, starts a log block (stateEstimate.x/y/z at 50 Hz), takes
off to 0.5 m with the high-level commander, goes to (START + (0.4, 0.3), 0.6), lands,
and checks each step from the logged position. Prints one JSON object with what it saw
and exits 0 when every check passed, 1 with the failed checks otherwise, 3 when cflib
cannot be imported.
"""

import argparse
import json
import sys
import threading
import time

try:
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.log import LogConfig
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
except ImportError as e:  # the Rust test skips on this exit code outside CI
    print(f"cflib is not installed: {e}", file=sys.stderr)
    sys.exit(3)

TAKEOFF_HEIGHT = 0.5
GOAL_OFFSET = (0.4, 0.3)
GOAL_HEIGHT = 0.6
MOVE_S = 2.0
SETTLE_S = 0.8
TOLERANCE_M = 0.08


class PositionLog:
    """The latest logged position and every sample since start."""

    def __init__(self):
        self.lock = threading.Lock()
        self.samples = []

    def on_data(self, timestamp, data, _config):
        with self.lock:
            self.samples.append(
                (timestamp, data["stateEstimate.x"], data["stateEstimate.y"], data["stateEstimate.z"])
            )

    def latest(self):
        with self.lock:
            return self.samples[-1] if self.samples else None

    def count(self):
        with self.lock:
            return len(self.samples)


def wait_for(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


def near(sample, target):
    return sample is not None and all(abs(a - b) <= TOLERANCE_M for a, b in zip(sample[1:], target))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("uri")
    parser.add_argument("--start", nargs=2, type=float, default=[0.0, 0.0], metavar=("X", "Y"))
    parser.add_argument("--report", help="also write the JSON summary here")
    args = parser.parse_args()
    x0, y0 = args.start
    seen = {"uri": args.uri}
    failed = []

    def check(name, ok, detail=None):
        seen[name] = ok if detail is None else {"ok": ok, "detail": detail}
        if not ok:
            failed.append(name)

    cflib.crtp.init_drivers()
    cf = Crazyflie(rw_cache=None)
    with SyncCrazyflie(args.uri, cf=cf) as scf:
        cf = scf.cf
        log_toc = cf.log.toc.toc
        param_toc = cf.param.toc.toc
        check("log_toc", "z" in log_toc.get("stateEstimate", {}), sorted(log_toc))
        check("param_toc", "enHighLevel" in param_toc.get("commander", {}), sorted(param_toc))
        scf.wait_for_params()

        updated = threading.Event()
        values = []

        def on_param(name, value):
            values.append((name, value))
            updated.set()

        cf.param.add_update_callback(group="commander", name="enHighLevel", cb=on_param)
        cf.param.set_value("commander.enHighLevel", "1")
        written = updated.wait(2.0)
        updated.clear()
        cf.param.request_param_update("commander.enHighLevel")
        read_back = updated.wait(2.0) and cf.param.get_value("commander.enHighLevel")
        check("param_set_and_read", written and read_back == "1", values)

        position = PositionLog()
        block = LogConfig(name="position", period_in_ms=20)
        for axis in ("x", "y", "z"):
            block.add_variable(f"stateEstimate.{axis}", "float")
        cf.log.add_config(block)
        block.data_received_cb.add_callback(position.on_data)
        block.start()
        check("log_data", wait_for(lambda: position.count() >= 5, 2.0), position.count())

        cf.supervisor.send_arming_request(True)
        hl = cf.high_level_commander
        hl.takeoff(TAKEOFF_HEIGHT, MOVE_S)
        time.sleep(MOVE_S + SETTLE_S)
        after_takeoff = position.latest()
        check("takeoff", near(after_takeoff, (x0, y0, TAKEOFF_HEIGHT)), after_takeoff)

        goal = (x0 + GOAL_OFFSET[0], y0 + GOAL_OFFSET[1], GOAL_HEIGHT)
        hl.go_to(goal[0], goal[1], goal[2], 0.0, MOVE_S)
        time.sleep(MOVE_S + SETTLE_S)
        after_go_to = position.latest()
        check("go_to", near(after_go_to, goal), after_go_to)

        hl.land(0.0, MOVE_S)
        time.sleep(MOVE_S + SETTLE_S)
        hl.stop()
        after_land = position.latest()
        check("land", after_land is not None and after_land[3] < 0.05, after_land)
        block.stop()
        seen["log_samples"] = position.count()

    seen["failed"] = failed
    text = json.dumps(seen)
    print(text)
    if args.report:
        with open(args.report, "w") as f:
            f.write(text)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
