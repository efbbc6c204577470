"""The pace of a real-time flight's setpoint stream, read from its flight log on the vehicle clock.

A command record's `t` is the vehicle time (the autopilot's boot clock) of the sample it
answered. A healthy loop steps once per control period, so most intervals between commands
are one period on that clock; a loaded machine only lengthens some of them (a late tick answers
a later sample, or the same sample twice: an interval of 0). A rate in setpoints per wall-clock
second mixes both; the lower quartile of the intervals is the loop's own period as long as a
quarter of the ticks come on time, and moves with a loop that is paced wrong (half rate: two
periods; twice the rate: half a period or 0).
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

# a tick stepped on the wrong period moves the quartile by a whole period or more: 20 % is the
# margin for the clock's 1 ms steps, not for load
PERIOD_TOLERANCE = 0.2
# the SITL leaves offboard after 1 s without a setpoint (PX4's COM_OF_LOSS_T); an interval of
# a quarter of that on the vehicle clock is a loop that blocked, not a busy machine, whose
# stalls the in-process SITL shares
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
    lower_quartile = statistics.quantiles(gaps, n=4)[0]
    assert abs(lower_quartile - period) <= PERIOD_TOLERANCE * period, \
        f"lower quartile of the intervals {lower_quartile * 1e3:.1f} ms, period {period * 1e3:.1f} ms"
    assert max(gaps) < MAX_GAP_S, f"a {max(gaps):.3f} s gap in the setpoint stream (vehicle clock)"
