#!/usr/bin/env python3
"""Run cflib's memory-list discovery against given answers and print what it sent and found.

Reads one JSON object from stdin:
  {"answers": {"<hex of a request packet>": "<hex of the drone's answer>", …}}
and runs cflib's `Memory.refresh` (the memory subsystem's count request, then one details
request per id, each sent after the previous answer) against a stand-in Crazyflie that
answers each request it is sent with the answer given for its bytes (none: the refresh
stops there). Prints one JSON object:
  {"sent": ["<hex packet>", …], "memories": [{"id": I, "type": T, "size": S}, …],
   "done": true|false}
"done" is whether cflib called the refresh's completion callback. Exits 3 when cflib
cannot be imported.
"""

import json
import sys

try:
    from cflib.crazyflie.mem import Memory
    from cflib.crtp.crtpstack import CRTPPacket
    from cflib.utils.callbacks import Caller
except ImportError as e:  # the Rust test skips on this exit code outside CI
    print(f"cflib is not installed: {e}", file=sys.stderr)
    sys.exit(3)


class StandIn:
    """Stands in for the Crazyflie: keeps every packet cflib sends, queues its answer."""

    def __init__(self, answers):
        self.answers = answers
        self.sent = []
        self.pending = []
        self.callback = None
        self.disconnected = Caller()

    def add_port_callback(self, port, callback):
        self.callback = callback

    def send_packet(self, pk, expected_reply=(), resend=False, timeout=0.2):
        raw = bytes([pk.header]) + bytes(pk.data)
        self.sent.append(raw.hex())
        answer = self.answers.get(raw.hex())
        if answer is not None:
            self.pending.append(bytes.fromhex(answer))


def main():
    job = json.load(sys.stdin)
    cf = StandIn(job["answers"])
    memory = Memory(cf)
    done = []
    memory.refresh(lambda: done.append(True))
    # Deliver the answers one at a time, as the radio would, until cflib stops asking.
    while cf.pending:
        raw = cf.pending.pop(0)
        cf.callback(CRTPPacket(raw[0], raw[1:]))
    memories = [{"id": m.id, "type": m.type, "size": m.size} for m in memory.mems]
    print(json.dumps({"sent": cf.sent, "memories": memories, "done": bool(done)}))


if __name__ == "__main__":
    main()
