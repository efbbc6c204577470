"""Columns of a flight, for plots: what was observed, what the law computed, what happened."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.frames import quat_to_euler
from offboard.types import Command, ControllerStatus, Observation


@dataclass
class FlightSeries:
    """Plain lists (one entry per record); times in seconds on the log's clock."""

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
    events: list = field(default_factory=list)     # (t, 'tr'|'fs', text)
    target_ned_m: tuple | None = None
    desired_rel_m: tuple | None = None
    mount_rpy_deg: tuple = (0.0, 0.0, 0.0)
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
        t = fields[0]
        if t is None:
            return
        if kind == "tr":
            text = f"{fields[1]} -> {fields[2]}"
        else:
            text = f"FAILSAFE {fields[1]}: {fields[2]}"
        self.events.append((float(t), kind, text))
