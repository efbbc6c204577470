"""Transitions and failsafes on the samples' time axis (vehicle time), in order.

Logs of format version 1 carry, per contract, `t` on the vehicle clock and `t_host` beside it
(and a failsafe's `t_servo`). Older logs mixed clocks, and `align()` says so and repairs what it
can:
  - in real-time flights transitions were stamped with the host's monotonic clock (hundreds
    of seconds) while samples are on the autopilot's boot clock (0-20 s). Both clocks run at
    one second per second, so one offset maps them: taken where a transition and a record
    coincide (the first setpoint is sent on the tick that enters `prestream`; telemetry before
    that: the first sample), and the plot says it was mapped;
  - failsafes after engagement were stamped relative to it: they are moved to engagement + t.
Pure: no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

NUMBER = (int, float)


@dataclass
class Event:
    """One transition ('tr') or failsafe ('fs'). t: vehicle time (s) once aligned."""

    t: float
    kind: str
    texts: tuple[str, ...]
    t_host: float | None = None
    t_servo: float | None = None

    @property
    def src(self) -> str:
        return self.texts[0] if self.kind == "tr" and self.texts else ""

    @property
    def dst(self) -> str:
        return self.texts[1] if self.kind == "tr" and len(self.texts) > 1 else ""

    def text(self) -> str:
        if self.kind == "tr":
            return f"{self.src} -> {self.dst}"
        kind = self.texts[0] if self.texts else "?"
        action = self.texts[1] if len(self.texts) > 1 else ""
        return f"FAILSAFE {kind}: {action}"


def parse(kind: str, fields: list) -> Event | None:
    """A tr/fs record's fields (after the kind) -> Event. Accepts the layouts logs have had:
    [t, from, to, reason] / [t, kind, action, message]; numbers after t are t_host then
    t_servo; a trailing object may hold t_host / t_servo. None when t is missing."""
    if not fields or not isinstance(fields[0], NUMBER):
        return None
    rest = list(fields[1:])
    extra = rest.pop() if rest and isinstance(rest[-1], dict) else {}
    numbers: list = []
    while rest and (rest[0] is None or isinstance(rest[0], NUMBER)) and not isinstance(rest[0], bool):
        numbers.append(rest.pop(0))
    t_host = extra.get("t_host", numbers[0] if numbers else None)
    t_servo = extra.get("t_servo", numbers[1] if len(numbers) > 1 else None)
    return Event(float(fields[0]), kind, tuple(str(x) for x in rest),
                 None if t_host is None else float(t_host), None if t_servo is None else float(t_servo))


@dataclass
class Aligned:
    events: list[Event] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what was repaired, for the plot


def align(events: list[Event], sample_t0: float | None, sample_t1: float | None,
          first_command_t: float | None = None, margin_s: float = 5.0) -> Aligned:
    """Put events on the samples' clock and in time order (see the module doc)."""
    out = Aligned([Event(e.t, e.kind, e.texts, e.t_host, e.t_servo) for e in events])
    evs = out.events
    new_format = any(e.t_host is not None for e in evs)
    if not new_format and evs:
        _failsafes_from_servo_relative(out)
        if sample_t0 is not None and sample_t1 is not None:
            _host_to_vehicle(out, sample_t0, sample_t1, first_command_t, margin_s)
    evs.sort(key=lambda e: e.t)  # stable: same-tick events keep their recorded order
    return out


def _servo_t(evs: list[Event]) -> float | None:
    return next((e.t for e in evs if e.kind == "tr" and e.dst == "servo"), None)


def _failsafes_from_servo_relative(out: Aligned) -> None:
    t_servo0 = _servo_t(out.events)
    t_end = max((e.t for e in out.events if e.kind == "tr"), default=None)
    if t_servo0 is None or t_end is None:
        return
    moved = 0
    for e in out.events:
        # old rule: after engagement a failsafe's t was relative to it (0 .. flight length)
        if e.kind == "fs" and 0.0 <= e.t < t_servo0 and t_servo0 + e.t <= t_end + 1e-6:
            e.t_servo, e.t = e.t, t_servo0 + e.t
            moved += 1
    if moved:
        out.notes.append(f"old log: {moved} failsafe time(s) were relative to the servo engagement; "
                         f"drawn at engagement + t")


def _host_to_vehicle(out: Aligned, t0: float, t1: float, first_command_t: float | None, margin_s: float) -> None:
    evs = out.events
    outside = [e for e in evs if not t0 - margin_s <= e.t <= t1 + margin_s]
    if not outside:
        return
    if len(outside) < len(evs):
        out.notes.append(f"{len(outside)} event time(s) outside the samples' {t0:.1f}-{t1:.1f} s: left as recorded")
        return
    # every event off the axis: the host clock. One offset from a moment both clocks saw.
    anchor = next((e for e in evs if e.kind == "tr" and e.dst == "prestream"), None)
    if anchor is not None and first_command_t is not None:
        offset, how = anchor.t - first_command_t, "the first setpoint (entering prestream)"
    else:
        first = min(evs, key=lambda e: e.t)
        offset, how = first.t - t0, "the first sample (the first event)"
    for e in evs:
        e.t_host, e.t = e.t, e.t - offset
    out.notes.append(f"old log: event times were on the host clock ({offset:+.1f} s from the vehicle's); "
                     f"mapped by {how}, to about one control tick")
