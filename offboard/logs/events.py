"""Transitions and failsafes on the samples' time axis (vehicle time), in order.

Logs of format version 2 (offboard/logs/format.py) carry `t` on the vehicle clock (null before
the first sample) with `t_host` beside it (and a failsafe's `t_servo`): they are only sorted.
Version 1 logs mixed clocks, and `align(..., legacy=True)` says so and repairs what it can:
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
    """One transition ('tr'), failsafe ('fs') or injected fault ('fi'). t: vehicle time (s) once aligned."""

    t: float | None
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
        first = self.texts[0] if self.texts else "?"
        second = self.texts[1] if len(self.texts) > 1 else ""
        return f"FAULT {first} {second}" if self.kind == "fi" else f"FAILSAFE {first}: {second}"


def _is_num(x) -> bool:
    return x is None or (isinstance(x, NUMBER) and not isinstance(x, bool))


def parse(kind: str, fields: list) -> Event | None:
    """A tr/fs record's fields (after the kind) -> Event. Accepts the layouts logs have had:
    version 2 [t|null, from, to, reason, t_host] / [t|null, kind, action, message, t_host,
    t_servo|null]; version 1 the same without the trailing times; numbers right after t or a
    trailing object holding t_host / t_servo are read too. None when the record has no time."""
    if not fields or not _is_num(fields[0]):
        return None
    rest = list(fields[1:])
    extra = rest.pop() if rest and isinstance(rest[-1], dict) else {}
    lead: list = []
    while rest and _is_num(rest[0]):
        lead.append(rest.pop(0))
    trail: list = []
    while rest and _is_num(rest[-1]):
        trail.insert(0, rest.pop())
    times = lead or trail
    t_host = extra.get("t_host", times[0] if times else None)
    t_servo = extra.get("t_servo", times[1] if len(times) > 1 else None)
    t = fields[0]
    if t is None and t_host is None:
        return None
    return Event(None if t is None else float(t), kind, tuple(str(x) for x in rest),
                 None if t_host is None else float(t_host), None if t_servo is None else float(t_servo))


@dataclass
class Aligned:
    events: list[Event] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # what was repaired, for the plot


def align(events: list[Event], sample_t0: float | None, sample_t1: float | None,
          first_command_t: float | None = None, margin_s: float = 5.0, legacy: bool | None = None) -> Aligned:
    """Put events on the samples' clock and in time order (see the module doc).

    legacy: True for an own log of format version 1 (mixed clocks), False for logs whose
    event times are on the vehicle clock (version 2, and the autopilots' own logs); None:
    decided by the events (any t_host means version 2)."""
    out = Aligned([Event(e.t, e.kind, e.texts, e.t_host, e.t_servo) for e in events])
    evs = out.events
    if legacy is None:
        legacy = not any(e.t_host is not None for e in evs)
    # an event before the first sample (t null: connect -> telemetry) sits at the axis start
    early = sample_t0 if sample_t0 is not None else 0.0
    for e in evs:
        if e.t is None:
            e.t = early
    if legacy and evs:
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
