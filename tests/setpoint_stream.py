"""The pace of a real-time flight's setpoint stream, read from its flight log on the vehicle clock.

A command record's `t` is the vehicle time (the autopilot's boot clock) of the sample it
answered. A healthy loop steps once per control period, so most intervals between commands
are one period on that clock. A loaded machine only stretches some of them: a late tick answers
a later sample (two periods, three) or, now and then, the same sample twice (an interval of 0).
A rate in setpoints per wall-clock second mixes the loop with the machine's load; these checks
read the distribution instead, with a margin far outside what load does to it:
  - the period is there: at least a tenth of the intervals are one period (most of them on an
    idle machine, still about half on one loaded far beyond its cores); a loop paced at half
    the rate, or slower, has none;
  - no gap that a loop which blocked would leave (a stall of the whole process moves the
    in-process SITL on by at most its 50 ms step cap, so load leaves much shorter gaps).
A loop a little slower than its period cannot be told from a loaded one this way.
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

PERIOD_TOLERANCE = 0.2      # of a period: the vehicle clock's 1 ms steps
MIN_ON_PERIOD = 0.10        # share of the intervals that are one period
# the SITL leaves offboard after 1 s without a setpoint (PX4's COM_OF_LOSS_T); a quarter of that
MAX_GAP_S = 0.25


def servo_setpoint_times_s(log_dir: Path) -> list[float]:
    """Vehicle times (s) of the commands sent while in servo, in order."""
    t_start = t_end = None
    times: list[float] = []
    with open(Path(log_dir) / "flight.jsonl") as f:
        for line in f:
            rec = json.loads(line)
            if rec[0] == "tr" and rec[3] == "servo" and t_start is None:
                t_start = rec[1]
            elif rec[0] == "tr" and rec[2] == "servo" and t_end is None:
                t_end = rec[1]
            elif rec[0] == "c":
                times.append(rec[1])
    assert t_start is not None and t_end is not None, "the log has no complete servo phase"
    return [t for t in times if t_start <= t <= t_end]


def assert_paced(log_dir: Path, rate_hz: float) -> None:
    """The servo's setpoints step on the control period on the vehicle clock, without a gap."""
    times = servo_setpoint_times_s(log_dir)
    assert len(times) > 100, f"only {len(times)} setpoints in servo"
    gaps = [b - a for a, b in zip(times, times[1:])]
    period = 1.0 / rate_hz
    on_period = sum(abs(g - period) <= PERIOD_TOLERANCE * period for g in gaps) / len(gaps)
    shares = f"one period {on_period:.0%} of the intervals, median {statistics.median(gaps) * 1e3:.0f} ms"
    assert on_period >= MIN_ON_PERIOD, f"the {period * 1e3:.0f} ms period is missing: {shares}"
    assert max(gaps) < MAX_GAP_S, f"a {max(gaps):.3f} s gap in the setpoint stream (vehicle clock): {shares}"
