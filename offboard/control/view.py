"""Keep the target in the camera's view: the visibility limit on the rate setpoint.

Without it, a start with the target near the edge of the view loses it at the first tilt: to
accelerate towards the target the vehicle tilts its thrust towards it, which turns a downward
camera away from it (ArduPilot, start (-0.04, 1.25, -0.5): the far corner at 71 deg of the
75 deg half-view at engagement, lost after 4 deg of roll; while it was lost the last rate
setpoint was repeated and the vehicle rolled on to 31.5 deg).

Kinematics (body FRD; b: unit bearing of a target point, a: the camera's optical axis, both in
the body frame; theta = angle(b, a)): a rotation Omega moves a fixed point's bearing by
b' = -Omega x b, so theta' = Omega . n with n = (b x a) / |b x a| (the vehicle's own translation
adds a term the law does not command through the rates, and it brings an off-centre target
towards the centre when the vehicle flies towards it). The limit: theta' <= (theta_max - theta)
/ approach_s (limits.view_time_s), at most 0 past theta_max (never rotate the target further out). Where a point
would break it, the roll/pitch setpoint is scaled down (the yaw rate kept) until none does:
scaling keeps the law's direction (removing the excess along n instead turns a roll towards
the target into a pitch about it, a rotation the law never asked for) and keeps the tilt limit
satisfied, whose bound is also >= 0. Pure: floats in, floats out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from offboard.types import Vec3

VIEW_MARGIN_DEG = 3.0   # kept inside the half field of view: the inner loop's overshoot past a cut


def view_limit(wx: float, wy: float, wz: float, bearings_frd: Sequence[Vec3], axis_frd: Vec3,
               theta_max_rad: float, approach_s: float) -> tuple[float, float, bool]:
    """(wx, wy) with the rotation that takes any target point towards the edge of the view
    slowed as in the module docstring; the flag says whether anything was removed. rad/s, FRD."""
    ax, ay, az = axis_frd
    scale = 1.0
    for bx, by, bz in bearings_frd:
        # n = b x a
        nx, ny, nz = by * az - bz * ay, bz * ax - bx * az, bx * ay - by * ax
        s = math.sqrt(nx * nx + ny * ny + nz * nz)
        if s < 1e-6:
            continue  # on the axis: any rotation moves it out by second order only
        theta = math.atan2(s, bx * ax + by * ay + bz * az)
        room = theta_max_rad - theta
        allowed = room / approach_s if approach_s > 0.0 else (math.inf if room > 0.0 else 0.0)
        if allowed < 0.0:
            allowed = 0.0
        out_xy = (wx * nx + wy * ny) / s      # the roll/pitch part of theta'
        budget = allowed - wz * nz / s        # what the yaw rate leaves of the allowance
        if out_xy > 0.0 and out_xy * scale > budget:
            scale = max(0.0, budget / out_xy)
    if scale < 1.0:
        return wx * scale, wy * scale, True
    return wx, wy, False
