#!/usr/bin/env python3
"""Watch a flockd swarm over Zenoh with the eclipse-zenoh Python API.

    python3 scripts/zenoh_swarm_client.py --connect tcp/127.0.0.1:7447 [--swarm lab]

Subscribes to `flockd/**` (every swarm's messages, or `flockd/<swarm>/**` with --swarm),
prints one JSON line per message decoded as the README's "Reading the swarm from other
tools" documents it ({"key", "swarm", "station", "topic", "seq", "sent_at", "kind", and for
`states` the drones' "name", "position", "velocity", "phase"}), and with --swarm asks which
stations are running (their liveliness tokens `flockd/<swarm>/*`) before it exits. A
message whose key and contents disagree is printed as {"error": ...}.

Options: --states N stops after N `states` messages; --timeout S gives up after S seconds
(exit status 1); --token NAME declares the liveliness token `flockd/<swarm>/NAME` while it
runs, so the stations see this client join and leave. Multicast scouting is off: the
client only talks to the endpoints given.
"""
import argparse
import json
import sys
import time

import zenoh


def config(connect):
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("connect/endpoints", json.dumps(connect))
    conf.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def decode(key, payload):
    """One message as the documented JSON, checked against its key."""
    parts = key.split("/")
    if len(parts) < 4 or parts[0] != "flockd":
        return {"key": key, "error": "not a flockd message key"}
    swarm, station, topic = parts[1], parts[2], "/".join(parts[3:])
    try:
        message = json.loads(payload)
    except ValueError as e:
        return {"key": key, "error": f"payload is not JSON: {e}"}
    body = message.get("body", {})
    if (message.get("swarm"), message.get("station"), body.get("kind")) != (swarm, station, topic):
        return {"key": key, "error": "key and contents disagree"}
    out = {
        "key": key,
        "swarm": swarm,
        "station": station,
        "topic": topic,
        "seq": message["seq"],
        "sent_at": message["sent_at"],
        "kind": body["kind"],
    }
    if topic == "states":
        out["drones"] = [
            {
                "name": d["name"],
                "position": d["position"],
                "velocity": d["velocity"],
                "phase": d["phase"],
            }
            for d in body["drones"]
        ]
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connect", action="append", required=True, help="Zenoh endpoint")
    parser.add_argument("--swarm", help="only this swarm")
    parser.add_argument("--states", type=int, help="stop after this many states messages")
    parser.add_argument("--timeout", type=float, help="give up after this many seconds")
    parser.add_argument("--token", help="declare flockd/<swarm>/TOKEN while running")
    args = parser.parse_args()
    if args.token and not args.swarm:
        parser.error("--token needs --swarm")

    session = zenoh.open(config(args.connect))
    token = None
    if args.token:
        token = session.liveliness().declare_token(f"flockd/{args.swarm}/{args.token}")
    keys = f"flockd/{args.swarm}/**" if args.swarm else "flockd/**"
    subscriber = session.declare_subscriber(keys)
    deadline = time.monotonic() + args.timeout if args.timeout else None
    states = 0
    status = 0
    while args.states is None or states < args.states:
        if deadline is not None and time.monotonic() > deadline:
            print(json.dumps({"error": f"timed out after {args.timeout} s"}), flush=True)
            status = 1
            break
        sample = subscriber.try_recv()
        if sample is None:
            time.sleep(0.01)
            continue
        line = decode(str(sample.key_expr), sample.payload.to_bytes())
        states += line.get("kind") == "states"
        print(json.dumps(line), flush=True)
    if args.swarm:
        replies = session.liveliness().get(f"flockd/{args.swarm}/*", timeout=5)
        stations = sorted(
            str(r.ok.key_expr).split("/")[2] for r in replies if r.ok is not None
        )
        print(json.dumps({"stations": stations}), flush=True)
    if token is not None:
        token.undeclare()
    subscriber.undeclare()
    session.close()
    return status


if __name__ == "__main__":
    sys.exit(main())
