#!/usr/bin/env python3
"""Print the radio bytes cflib builds for trajectory-memory uploads.

Reads one JSON object from stdin:
  {"memory_id": M,
   "uploads": [{"address": A, "pieces": [{"x": [8 floats], "y": …, "z": …, "yaw": …,
                                          "duration": D}, …]}
               | {"address": A, "data_hex": "…"}, …]}
and prints one JSON object: {"uploads": [["<hex packet>", …], …]}, each upload as cflib's
memory subsystem sends it to a trajectory memory of id M (default 0; the pieces packed by
`Poly4D.pack`, the bytes split into write packets by cflib's write request, each next
packet sent after the previous one was answered). Exits 3 when cflib cannot be imported.
"""

import json
import sys

try:
    from cflib.crazyflie.mem import _WriteRequest
    from cflib.crazyflie.mem.trajectory_memory import Poly4D
except ImportError as e:  # the Rust test skips on this exit code outside CI
    print(f"cflib is not installed: {e}", file=sys.stderr)
    sys.exit(3)


class Recorder:
    """Stands in for the Crazyflie: keeps every packet cflib sends."""

    def __init__(self):
        self.packets = []

    def send_packet(self, pk, expected_reply=(), resend=False, timeout=0.2):
        self.packets.append(bytes([pk.header]) + bytes(pk.data))


class TrajectoryMemory:
    """The memory element cflib writes to: only its id matters to the write request."""

    def __init__(self, memory_id):
        self.id = memory_id


def upload_bytes(upload):
    if "data_hex" in upload:
        return bytes.fromhex(upload["data_hex"])
    data = bytearray()
    for p in upload["pieces"]:
        piece = Poly4D(
            p["duration"],
            Poly4D.Poly(p["x"]),
            Poly4D.Poly(p["y"]),
            Poly4D.Poly(p["z"]),
            Poly4D.Poly(p["yaw"]),
        )
        data += piece.pack()
    return bytes(data)


def packets(upload, memory_id):
    cf = Recorder()
    memory = TrajectoryMemory(memory_id)
    request = _WriteRequest(memory, upload["address"], upload_bytes(upload), cf)
    request.start()
    # Answer each write as the firmware does (same address, status 0) until cflib is done.
    while not request.write_done(request._current_addr):
        pass
    return [p.hex() for p in cf.packets]


def main():
    job = json.load(sys.stdin)
    memory_id = job.get("memory_id", 0)
    print(json.dumps({"uploads": [packets(u, memory_id) for u in job["uploads"]]}))


if __name__ == "__main__":
    main()
