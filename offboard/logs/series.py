"""Columns of a flight, for plots: what was observed, what the law computed, what happened."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.frames import quat_to_euler
from offboard.logs.events import align
from offboard.logs.events import parse as parse_event
from offboard.types import Command, ControllerStatus, Observation


@dataclass
class FlightSeries:
    """Plain lists (one entry per record); times in seconds on the vehicle's clock (events
    once finish() has aligned them)."""

    obs_t: list = field(default_factory=list)
    euler: list = field(default_factory=list)      # (roll, pitch, yaw) rad
    rate: list = field(default_factory=list)       # measured body rates, rad/s FRD
    pos: list = field(default_factory=list)        # NED m, or None
    bearings: list = field(default_factory=list)   # tuple of body bearings, or None
    st_t: list = field(default_factory=list)
    delta: list = field(default_factory=list)      # (|d1|, |d2|, |d3|, |d4|)
    L: list = field(default_factory=list)
    u_n: list = field(default_factory=list)
    cmd_t: list = field(default_factory=list)
    cmd_rate: list = field(default_factory=list)   # rad/s FRD
    cmd_thrust: list = field(default_factory=list) # 0..1
    events: list = field(default_factory=list)     # (t, 'tr'|'fs', text), vehicle time, in order
    raw_events: list = field(default_factory=list) # Event as recorded (offboard/logs/events.py)
    notes: list = field(default_factory=list)      # clock repairs made by finish(), for the plot
    legacy_clocks: bool | None = None              # own log of format version 1 (see events.align)
    _clock_notes: list = field(default_factory=list, repr=False)
    target_ned_m: tuple | None = None
    desired_rel_m: tuple | None = None
    mount_rpy_deg: tuple = (0.0, 0.0, 0.0)
    controller: str | None = None                  # the law that flew (log meta): backstepping | ibvs | pbvs
    title: str = ""

    def add_obs(self, o: Observation) -> None:
        self.obs_t.append(o.t_s)
        self.euler.append(quat_to_euler(o.q_wxyz))
        self.rate.append(o.rate_frd_rad_s)
        self.pos.append(o.pos_ned_m)
        self.bearings.append(o.bearings_frd)

    def add_status(self, s: ControllerStatus) -> None:
        if s.extra.get("fault"):
            return  # a hold: no law values to show
        self.st_t.append(s.t_s)
        self.delta.append(tuple(math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                                for v in (s.delta1, s.delta2, s.delta3, s.delta4)))
        self.L.append(s.L)
        self.u_n.append(s.u_n)

    def add_command(self, c: Command) -> None:
        self.cmd_t.append(c.t_s)
        self.cmd_rate.append(c.rate_frd_rad_s)
        self.cmd_thrust.append(c.thrust_norm)

    def add_event(self, kind: str, fields: list) -> None:
        ev = parse_event(kind, fields)
        if ev is not None:
            self.raw_events.append(ev)

    def finish(self) -> None:
        """Events on the samples' clock, in time order (old logs' mixed clocks repaired and
        noted in `notes`)."""
        t0 = min(self.obs_t[0], self.cmd_t[0]) if self.obs_t and self.cmd_t else (self.obs_t or self.cmd_t or [None])[0]
        t1 = max(self.obs_t[-1] if self.obs_t else -math.inf, self.cmd_t[-1] if self.cmd_t else -math.inf)
        res = align(self.raw_events, t0, t1 if math.isfinite(t1) else None,
                    next((t for t in self.cmd_t if t > 0.0), None),  # v1 stamped a stale hold 0.0
                    legacy=self.legacy_clocks)
        self.events = [(e.t, e.kind, e.text()) for e in res.events]
        self.notes = [n for n in self.notes if n not in self._clock_notes] + res.notes
        self._clock_notes = list(res.notes)
