"""MAVLink codec CPU on the lockstep paths: the link's (pymavlink) and the SITL's (sitl/wire.py).

link receive: the bytes the SITL sent during one default PX4 lockstep mission, parsed chunk by
chunk (as PymavlinkLink.poll receives them) by pymavlink's parse_buffer; us per message, and the
messages per mission (the link stops the streams it does not read).
link setpoint encode: SET_ATTITUDE_TARGET by pymavlink (encode + pack), us per message.
SITL receive: the link's bytes of the same mission, chunk by chunk, decoded by pymavlink's
parse_buffer and by sitl.wire.parse; us per message, ratio wire / pymavlink.
SITL advance per mission: SimVehicle.advance with the endpoint's packers (sitl.wire) off
(pymavlink objects + pack) and on; CPU s of the whole advance, physics included.
Medians of --repeats (interleaved); ratios sitl.wire / pymavlink.
Usage: python tools/bench_codec.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

import sitl.sim as sim
from offboard.config import load_config
from sitl import wire
from sitl.harness.missions import fly_mission


def record_mission() -> tuple[list[bytes], list[bytes]]:
    """The SITL's output chunks and its input chunks of one default PX4 mission, in order."""
    down: list[bytes] = []
    up: list[bytes] = []
    advance, receive = sim.SimVehicle.advance, sim.SimVehicle.receive

    def tap_advance(self, dt_s, _advance=advance):
        b = _advance(self, dt_s)
        if b:
            down.append(b)
        return b

    def tap_receive(self, data, _receive=receive):
        up.append(bytes(data))
        return _receive(self, data)
    sim.SimVehicle.advance, sim.SimVehicle.receive = tap_advance, tap_receive
    try:
        fly_mission(load_config(autopilot="px4"), "px4")
    finally:
        sim.SimVehicle.advance, sim.SimVehicle.receive = advance, receive
    return down, up


def parse_us(chunks: list[bytes]) -> tuple[float, int]:
    """pymavlink's parse_buffer: (us per message, messages)."""
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    n = 0
    t = time.process_time()
    for c in chunks:
        n += len(mav.parse_buffer(c) or ())
    return (time.process_time() - t) / n * 1e6, n


def wire_parse_us(chunks: list[bytes]) -> float:
    """sitl.wire.parse, pymavlink for what it declines (as the endpoint does): us per message."""
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    n = 0
    t = time.process_time()
    for c in chunks:
        msgs = wire.parse(c) if mav.buf_len() == 0 else None
        n += len(msgs if msgs is not None else mav.parse_buffer(c) or ())
    return (time.process_time() - t) / n * 1e6


def encode_us(n: int = 20000) -> float:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    q = [1.0, 0.0, 0.0, 0.0]
    t = time.process_time()
    for i in range(n):
        mav.set_attitude_target_encode(i, 1, 1, 7, q, 0.1, 0.2, 0.3, 0.5).pack(mav)
    return (time.process_time() - t) / n * 1e6


def sitl_advance_s(use_wire: bool) -> float:
    spent = [0.0]
    advance = sim.SimVehicle.advance

    def timed(self, dt_s, _advance=advance):
        self.endpoint._fast = use_wire and self.endpoint._fast
        t = time.process_time()
        b = _advance(self, dt_s)
        spent[0] += time.process_time() - t
        return b
    sim.SimVehicle.advance = timed
    try:
        fly_mission(load_config(autopilot="px4"), "px4")
    finally:
        sim.SimVehicle.advance = advance
    return spent[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    down, up = record_mission()
    rx = [parse_us(down) for _ in range(a.repeats)]
    print(f"link receive (pymavlink): {statistics.median(r[0] for r in rx):.3f} us/message, "
          f"{rx[0][1]} messages per mission")
    print(f"link setpoint encode (pymavlink): {statistics.median(encode_us() for _ in range(a.repeats)):.3f} us/message")
    rows = [
        ("SITL receive, us/message", lambda: parse_us(up)[0], lambda: wire_parse_us(up)),
        ("SITL advance per mission, CPU s", lambda: sitl_advance_s(False), lambda: sitl_advance_s(True)),
    ]
    print(f"{'case':34s} {'pymavlink':>10s} {'sitl.wire':>10s} {'ratio':>7s}")
    for name, slow, fast in rows:
        s, f = [], []
        for _ in range(a.repeats):   # interleaved, so drift in the machine hits both alike
            s.append(slow())
            f.append(fast())
        ms, mf = statistics.median(s), statistics.median(f)
        print(f"{name:34s} {ms:10.3f} {mf:10.3f} {mf / ms:7.2f}")


if __name__ == "__main__":
    main()
