"""A position for the virtual camera that moves with the autopilot's velocity.

`offboard fly --camera virtual` synthesises bearings from a position. The autopilot's position
*estimate* wanders (GPS-like error: PX4 SIH +-0.6 m with a few seconds' correlation, and the
same in the SITL) while its velocity does not: a virtual target tied to that estimate moves by
the wander although nothing moved, and the servo chases it (measured in lockstep, PX4 preset:
~0.2 m mean error, never under 5 cm). A real camera sees a target that only moves when the
vehicle does, i.e. consistent with the velocity. So the camera position here is the velocity
integrated over the sample clock, pulled towards the estimate with a long time constant
(tau_s): the wander is averaged out, a velocity bias cannot run away.
"""

from __future__ import annotations

import math

from offboard.types import Observation, Vec3


class AnchoredPosition:
    """p' = v + (p_estimate - p) / tau_s, on the observations' own clock (t_s)."""

    def __init__(self, tau_s: float = 60.0, max_dt_s: float = 0.2):
        if not tau_s > 0.0:
            raise ValueError("tau_s must be > 0")
        self.tau_s = tau_s
        self.max_dt_s = max_dt_s
        self.pos: Vec3 | None = None
        self.t_s: float | None = None

    def reset(self) -> None:
        self.pos, self.t_s = None, None

    def update(self, obs: Observation) -> Vec3 | None:
        """The camera position at obs.t_s (None until an estimate arrived). Non-finite input
        or a jump of the clock (> max_dt_s, reboot) re-anchors to the estimate."""
        p = obs.pos_ned_m
        if p is None or not all(math.isfinite(c) for c in p):
            return self.pos
        v = obs.vel_ned_m_s
        dt = None if self.t_s is None else obs.t_s - self.t_s
        if self.pos is None or dt is None or not (0.0 <= dt <= self.max_dt_s) \
                or not all(math.isfinite(c) for c in v):
            self.pos, self.t_s = (float(p[0]), float(p[1]), float(p[2])), obs.t_s
            return self.pos
        a = min(1.0, dt / self.tau_s)
        self.pos = tuple(x + vi * dt + a * (pi - x) for x, vi, pi in zip(self.pos, v, p))  # type: ignore[assignment]
        self.t_s = obs.t_s
        return self.pos
