"""Return-to-launch and landing, shared by both flavours and parameterised by each one's
parameters through two hooks of the autopilot:

    ap.rtl_altitude_d() -> float     the NED down coordinate (m) to return at
    ap.land_speed_m_s(hagl_m) -> float   descent speed (m/s, down positive) at a height above ground

RTL: climb (never descend) to the return altitude where it is, fly home at that altitude, then
land at home; landing: descend at the flavour's land speed holding the horizontal position,
idle on the ground. Frames: NED, m, m/s.
"""

from __future__ import annotations

import math
from typing import Any


class ReturnAndLand:
    """RTL and LAND behaviour of one autopilot `ap` (its vehicle, position cascade, hooks)."""

    def __init__(self, ap: Any, landing_text: str | None = None, landing_severity: int | None = None):
        self.ap = ap
        self.landing_text = landing_text          # STATUSTEXT/event when RTL starts to land
        self.landing_severity = landing_severity
        self.alt_d = 0.0
        self.landing = False

    def start(self) -> None:
        """Entering RTL: fix the return altitude from where the vehicle is now."""
        self.landing = False
        self.alt_d = self.ap.rtl_altitude_d()

    def tick(self, dt: float) -> None:
        """One autopilot tick (dt s) of RTL."""
        ap = self.ap
        x = ap.v.body.x
        home = ap.home_ned
        if not self.landing:
            sp = (x[0], x[1], self.alt_d) if x[2] > self.alt_d + 0.5 else (home[0], home[1], self.alt_d)
            ap.pos.run(dt, sp, ap.yaw_sp)
            if math.hypot(x[0] - home[0], x[1] - home[1]) < 0.5 and abs(x[2] - self.alt_d) < 0.5:
                self.landing = True
                if self.landing_text is not None:
                    ap.event(self.landing_text, self.landing_severity)
        else:
            self.land(dt, (home[0], home[1]))

    def land(self, dt: float, xy: tuple[float, float]) -> None:
        """One tick of a vertical landing at the horizontal position xy (NED north, east, m)."""
        ap = self.ap
        v = ap.v
        x = v.body.x
        if v.landed:
            v.set_attitude(v.body.q_wxyz, 0.0)
            return
        vz = ap.land_speed_m_s(v.ground_d_m - x[2])
        ap.pos.run(dt, (xy[0], xy[1], x[2]), ap.yaw_sp, vz_sp=vz)
