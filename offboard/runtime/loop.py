"""The historic loop API, kept for callers written against it (sitl/render_loop.py): `Driver`
(now driver.py) and `run_lockstep(vehicle, feed, driver, rate_hz, max_time_s, after_tick)`.

New code: FlightRunner (runner.py), which owns the clock, judges, records events as they
happen and hands back on a time limit. This loop does none of that: it only ticks.
"""

from __future__ import annotations

from typing import Callable

from offboard.runtime.driver import BearingSource, Driver

__all__ = ["Driver", "BearingSource", "run_lockstep"]


def run_lockstep(vehicle, feed: Callable[[bytes], None], driver: Driver, rate_hz: float, max_time_s: float,
                 after_tick: Callable[[float], bool] | None = None) -> None:
    """Advance `vehicle` by 1/rate_hz per tick until the mission is done or max_time_s (vehicle
    time, s). feed: where the vehicle's output bytes go (the link's MemoryTransport.feed).
    after_tick(t) may return True to end the run early. Ctrl-C asks the mission to stop and
    ticks on until it has handed back (at most 10 s)."""
    dt = 1.0 / rate_hz
    stopping_since: float | None = None
    while vehicle.t_s < max_time_s:
        try:
            feed(vehicle.advance(dt))
            driver.tick(vehicle.t_s)
            if after_tick is not None and after_tick(vehicle.t_s):
                break
        except KeyboardInterrupt:
            driver.mission.stop("interrupted")
            stopping_since = vehicle.t_s if stopping_since is None else stopping_since
        if driver.mission.finished and after_tick is None:
            break
        if stopping_since is not None and (driver.mission.finished or vehicle.t_s - stopping_since > 10.0):
            break
