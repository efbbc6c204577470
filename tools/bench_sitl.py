"""Benchmark the lockstep SimVehicle in x real time, both flavours.

Each run flies 1 kHz physics, 100 Hz ATTITUDE (plus the flavour's other streams) and a 100 Hz
SET_ATTITUDE_TARGET stream. Prints medians of 5 runs, against the wall clock and against this
process's CPU time (the fair figure on a shared machine).

    python tools/bench_sitl.py [--secs 10]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.server import SimVehicle


def one(autopilot: str, secs: float) -> tuple[float, int, float]:
    sim = SimVehicle(autopilot, seed=0, boot_position_delay_s=0.0)   # fly at once, no boot wait
    enc = mav.MAVLink(None, 255, 190)

    def cmd(c: int, *p: float) -> None:
        pp = list(p) + [0.0] * (7 - len(p))
        sim.receive(mav.MAVLink_command_long_message(1, 1, c, 0, *pp).pack(enc))
        sim.advance(0.01)

    cmd(511, 30, 10000)                     # ATTITUDE 100 Hz on both flavours
    if autopilot == "px4":
        cmd(176, 1, 4, 3); cmd(400, 1); cmd(22, *([math.nan] * 7))
    else:
        for mid in (31, 105, 32):           # ArduPilot: ATTITUDE_QUATERNION, HIGHRES_IMU, LPN at 50 Hz
            cmd(511, mid, 20000)
        cmd(176, 1, 4); cmd(400, 1); cmd(22, 0, 0, 0, 0, 0, 0, 2.5)
    sim.advance(4.0)
    n_out = sim.tx_count
    t0 = time.perf_counter()
    c0 = time.process_time()
    for i in range(int(secs * 100)):
        sim.receive(mav.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0.0, 0.0, 0.0,
                                                            0.47).pack(enc))
        sim.advance(0.01)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return secs / wall, int((sim.tx_count - n_out) / secs), secs / max(cpu, 1e-9)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--secs", type=float, default=10.0, help="simulated seconds per run (default 10)")
    args = ap.parse_args(argv)
    for autopilot in ("px4", "ardupilot"):
        runs = [one(autopilot, args.secs) for _ in range(5)]
        xs = [r[0] for r in runs]
        cs = [r[2] for r in runs]
        print(f"{autopilot:9s}: median {statistics.median(xs):5.1f}x real time "
              f"(min {min(xs):.1f}, max {max(xs):.1f}; per CPU second {statistics.median(cs):.1f}x); "
              f"{runs[0][1]} messages/s out, 100 setpoints/s in")
    return 0


if __name__ == "__main__":
    sys.exit(main())
