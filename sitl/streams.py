"""Stream scheduling: which telemetry messages are due at a simulated instant.

Intervals in integer microseconds of simulated time (no float drift). A stream that fell behind
is never sent in a burst to catch up: its next due time moves to now + interval. Due streams
come out in the order their streams were first scheduled, so output bytes are reproducible.
"""

from __future__ import annotations

NEVER_US = 1 << 62


class StreamScheduler:
    """Per-message intervals (us) and next due times (us)."""

    def __init__(self, default_rates_us: dict[str, int]):
        self.defaults_us = dict(default_rates_us)
        self.rates_us: dict[str, int] = dict(default_rates_us)
        self.next_us: dict[str, int] = {}
        self.next_any_us = NEVER_US
        self._reschedule(0)

    def interval_us(self, name: str) -> int:
        """The current interval (us) of a stream (0: off)."""
        return self.rates_us.get(name, 0)

    def set_interval(self, name: str, interval_us: int, t_us: int) -> None:
        """Set a stream's interval (us; <= 0 stops it); its first message is due one interval on."""
        self.rates_us[name] = interval_us
        self._reschedule(t_us, name)

    def _reschedule(self, t_us: int, name: str | None = None) -> None:
        for n, iv in self.rates_us.items():
            if name is not None and n != name:
                continue
            if iv > 0:
                # at boot the heartbeat goes out at once, everything else one interval on
                self.next_us[n] = t_us + (iv if name is not None else (iv if n != "HEARTBEAT" else 0))
            else:
                self.next_us.pop(n, None)
        self.next_any_us = min(self.next_us.values()) if self.next_us else NEVER_US

    def due(self, t_us: int) -> list[str]:
        """Names of the streams due at t_us (us), their next due times advanced.
        Hot path (every due instant): one pass, no copy of the dict (only existing keys are
        reassigned, so iterating is safe), the minimum taken along; same result and order as
        advancing each due stream and then taking min() of all next due times."""
        out = []
        nxt = self.next_us
        rates = self.rates_us
        first = NEVER_US
        for n, due in nxt.items():
            if t_us >= due:
                iv = rates[n]
                nd = due + iv
                if nd <= t_us:      # never burst to catch up
                    nd = t_us + iv
                nxt[n] = due = nd
                out.append(n)
            if due < first:
                first = due
        self.next_any_us = first
        return out
