"""Touchdown: the product's own land detector, and the judge of a landing by truth.

`LandDetector` follows PX4's multicopter land detector (src/modules/land_detector/
MulticopterLandDetector.cpp) on what the product knows, the thrust it commands and the
vertical-speed estimate, on the vehicle clock:
- ground contact: thrust <= thr_min + 0.3 (hover - thr_min) and |vz| <= vz_max, held for a
  third of trigger_s (PX4: LNDMC_Z_VEL_MAX 0.25 m/s, LNDMC_TRIG_TIME 1 s);
- maybe landed: ground contact held, thrust <= thr_min + 0.1 (hover - thr_min) and roll/pitch
  rate <= 20 deg/s (LNDMC_ROT_MAX), for another third; once there the vz and rotation
  thresholds widen 2.5 times (the estimate degrades while the motors spin down);
- landed: maybe landed held for the last third.
A condition that fails drops its stage and every stage after it at once (PX4's hysteresis is
on the rising edge only). ArduCopter's detector (land_detector.cpp) asks the same of a
throttle at its lower limit and |vz| < 1 m/s for 1 s; PX4's is the stricter of the two.

`TouchdownWatch` judges the landing by the truth source: the first contact (camera within
CONTACT_TOL_M of its resting height), where (horizontal distance from the pad centre) and how
fast (vertical speed just before it), and whether it left the ground again (a bounce).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GROUND_CONTACT_THRUST = 0.3   # of the range thr_min .. hover
MAYBE_LANDED_THRUST = 0.1
ROT_MAX_RAD_S = math.radians(20.0)
WIDEN = 2.5
CONTACT_TOL_M = 0.02          # truth: camera this close to its resting height = in contact
AIRBORNE_M = 0.05             # truth: this far above it after a contact = airborne again


class _Rising:
    """A condition that must hold for hold_s before its state turns true; false at once."""

    __slots__ = ("hold_s", "since_s", "state")

    def __init__(self, hold_s: float):
        self.hold_s = hold_s
        self.since_s: float | None = None
        self.state = False

    def update(self, t_s: float, cond: bool) -> bool:
        if not cond:
            self.since_s, self.state = None, False
        elif self.since_s is None:
            self.since_s = t_s
        if cond and t_s - self.since_s >= self.hold_s:
            self.state = True
        return self.state


class LandDetector:
    """update(t_s, thrust_norm, hover_norm, vz_m_s, rate_xy_rad_s) -> stage:
    0 flying, 1 ground contact, 2 maybe landed, 3 landed. thr_min: the lowest thrust we send."""

    def __init__(self, thr_min_norm: float, vz_max_m_s: float = 0.25, trigger_s: float = 1.0):
        self.thr_min = thr_min_norm
        self.vz_max = vz_max_m_s
        third = trigger_s / 3.0
        self.contact = _Rising(third)
        self.maybe = _Rising(third)
        self.landed = _Rising(third)

    @property
    def stage(self) -> int:
        return 3 if self.landed.state else 2 if self.maybe.state else 1 if self.contact.state else 0

    def update(self, t_s: float, thrust_norm: float, hover_norm: float, vz_m_s: float, rate_xy_rad_s: float) -> int:
        if not all(map(math.isfinite, (t_s, thrust_norm, hover_norm))):
            return self.stage
        widen = WIDEN if self.maybe.state else 1.0
        span = max(hover_norm - self.thr_min, 0.0)
        still = math.isfinite(vz_m_s) and abs(vz_m_s) <= self.vz_max * widen
        contact = self.contact.update(t_s, still and thrust_norm <= self.thr_min + GROUND_CONTACT_THRUST * span)
        calm = math.isfinite(rate_xy_rad_s) and rate_xy_rad_s <= ROT_MAX_RAD_S * widen
        maybe = self.maybe.update(t_s, contact and calm and thrust_norm <= self.thr_min + MAYBE_LANDED_THRUST * span)
        self.landed.update(t_s, maybe)
        return self.stage


@dataclass
class TouchdownWatch:
    """Fed every tick with the truth position (NED, m, about the target centre) and velocity.
    pad_ned_m: the pad centre; rest_height_m: the camera's height above it at rest."""

    rest_height_m: float = 0.0
    pad_ned_m: tuple = (0.0, 0.0, 0.0)
    contact_t_s: float | None = None
    error_m: float | None = None          # horizontal, at first contact
    speed_m_s: float | None = None        # vertical, just before first contact (down positive)
    bounced: bool = False
    _prev: tuple = ()                     # the last two airborne samples (t, down, vd)

    def update(self, t_s: float, pos_ned_m, vel_ned_m_s=None) -> None:
        if pos_ned_m is None or not all(map(math.isfinite, pos_ned_m)):
            return
        h = self.pad_ned_m[2] - pos_ned_m[2] - self.rest_height_m
        vd = vel_ned_m_s[2] if vel_ned_m_s is not None and math.isfinite(vel_ned_m_s[2]) else None
        if self.contact_t_s is None:
            if h <= CONTACT_TOL_M:
                self.contact_t_s = t_s
                self.error_m = math.hypot(pos_ned_m[0] - self.pad_ned_m[0], pos_ned_m[1] - self.pad_ned_m[1])
                self.speed_m_s = self._speed_before()
            elif not self._prev or pos_ned_m[2] != self._prev[-1][1] or vd is not None:
                # (a truth source slower than the ticks repeats its sample: not a new one)
                self._prev = (self._prev + ((t_s, pos_ned_m[2], vd),))[-2:]
        elif h > AIRBORNE_M:
            self.bounced = True

    def _speed_before(self) -> float | None:
        """The vertical speed the vehicle arrived with: the last airborne sample's velocity,
        else the finite difference of the last two airborne samples (a simulator zeroes the
        velocity at contact, so the contact sample itself does not tell)."""
        if not self._prev:
            return None
        last = self._prev[-1]
        if last[2] is not None:
            return last[2]
        if len(self._prev) < 2:
            return None
        first = self._prev[0]
        dt = last[0] - first[0]
        return (last[1] - first[1]) / dt if dt > 0 else None
