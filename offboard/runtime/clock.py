"""The one time base of a flight: the runner owns the only clock and hands `now_s` to the
link and the mission; nothing else reads a clock on the per-tick path.

Two clocks, both in seconds on an arbitrary origin:
- `SimClock`: lockstep; the simulated vehicle's time, advanced by the runner (tests, `sim`).
- `MonotonicClock`: real time; `time.monotonic()` (never jumps with NTP or the wall clock).

Vehicle time (the autopilot's boot clock, `Observation.t_s`) is a different clock: it is what
log records are stamped with; the host clock here is what timeouts are measured on.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    """A host clock: `now()` in seconds, non-decreasing."""

    def now(self) -> float: ...


class SimClock:
    """Lockstep time: starts at t0_s and moves only when the runner advances it."""

    def __init__(self, t0_s: float = 0.0):
        self.t_s = float(t0_s)

    def now(self) -> float:
        return self.t_s

    def set(self, t_s: float) -> None:
        """Follow the vehicle's simulated time (never backwards)."""
        if t_s > self.t_s:
            self.t_s = float(t_s)

    def advance(self, dt_s: float) -> float:
        self.t_s += dt_s
        return self.t_s

    def __call__(self) -> float:
        return self.t_s


class MonotonicClock:
    """Real time: time.monotonic() (s)."""

    def now(self) -> float:
        return time.monotonic()

    def __call__(self) -> float:
        return time.monotonic()


def as_clock(c) -> Clock:
    """A Clock from a Clock or a bare `() -> float` callable (what fly_realtime accepts, e.g. time.monotonic)."""
    if hasattr(c, "now"):
        return c
    return _CallableClock(c)


class _CallableClock:
    def __init__(self, fn):
        self._fn = fn

    def now(self) -> float:
        return self._fn()

    def __call__(self) -> float:
        return self._fn()
