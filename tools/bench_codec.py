"""MAVLink codec CPU on the lockstep hot paths, fast path against pymavlink in the same process.

link receive: the bytes the SITL sent during one default PX4 lockstep mission, parsed chunk by
chunk (as PymavlinkLink.poll receives them) by pymavlink's MAVLink.parse_buffer and by
offboard.link.fast_rx.FastMAVLink; us per message.
setpoint encode: SET_ATTITUDE_TARGET by pymavlink (encode + pack) and by offboard.link.fast_tx.
SITL telemetry: SimVehicle.advance over one mission with the endpoint's struct packers
(sitl/wire.py) on and off (pymavlink objects + pack); CPU s of the whole advance, physics included.
Medians of --repeats; ratios fast / pymavlink. Usage: python tools/bench_codec.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.config import load_config
from offboard.link import fast_tx
from offboard.link.fast_rx import FastMAVLink
from sitl.harness.missions import fly_mission
import sitl.sim as sim


def record_downlink() -> list[bytes]:
    """The SITL's output chunks of one default PX4 mission, in order."""
    chunks: list[bytes] = []
    advance = sim.SimVehicle.advance

    def tap(self, dt_s, _advance=advance):
        b = _advance(self, dt_s)
        if b:
            chunks.append(b)
        return b
    sim.SimVehicle.advance = tap
    try:
        fly_mission(load_config(autopilot="px4"), "px4")
    finally:
        sim.SimVehicle.advance = advance
    return chunks


def parse_us(cls, chunks: list[bytes]) -> float:
    mav = cls(None)
    mav.robust_parsing = True
    n = 0
    t = time.process_time()
    for c in chunks:
        n += len(mav.parse_buffer(c) or ())
    return (time.process_time() - t) / n * 1e6


def encode_us(fast: bool, n: int = 20000) -> float:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    q = [1.0, 0.0, 0.0, 0.0]
    t = time.process_time()
    if fast:
        for i in range(n):
            fast_tx.set_attitude_target(mav, i, 1, 1, 7, q, 0.1, 0.2, 0.3, 0.5)
    else:
        for i in range(n):
            mav.set_attitude_target_encode(i, 1, 1, 7, q, 0.1, 0.2, 0.3, 0.5).pack(mav)
    return (time.process_time() - t) / n * 1e6


def sitl_advance_s(fast: bool) -> float:
    spent = [0.0]
    advance = sim.SimVehicle.advance

    def timed(self, dt_s, _advance=advance):
        self.endpoint._fast = fast and self.endpoint._fast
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
    chunks = record_downlink()
    rows = [
        ("link receive, us/message", lambda: parse_us(mavlink.MAVLink, chunks), lambda: parse_us(FastMAVLink, chunks)),
        ("setpoint encode, us/message", lambda: encode_us(False), lambda: encode_us(True)),
        ("SITL advance per mission, CPU s", lambda: sitl_advance_s(False), lambda: sitl_advance_s(True)),
    ]
    print(f"{'case':34s} {'pymavlink':>10s} {'fast':>10s} {'ratio':>7s}")
    for name, slow, fast in rows:
        s, f = [], []
        for _ in range(a.repeats):   # interleaved, so drift in the machine hits both alike
            s.append(slow())
            f.append(fast())
        ms, mf = statistics.median(s), statistics.median(f)
        print(f"{name:34s} {ms:10.3f} {mf:10.3f} {mf / ms:7.2f}")


if __name__ == "__main__":
    main()
