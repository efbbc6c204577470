"""Simulated camera: projects the target points into unit bearings from the TRUE pose.

Bearings come out in the body frame (FRD), in the order of the target points. The camera
frame is the body frame after the mount rotation R_bc (roll, pitch, yaw in degrees; zero
means the optical axis is body +z, i.e. looking down in level flight). A point outside the
field-of-view cone, or behind the camera, makes the whole target "not seen" (None): the
centroid feature needs every point. Noise is a seeded Gaussian tilt of each bearing.

A nested pad (`sets`: the point indices of each marker, e.g. the big one's and the small
one's) is judged per point set: the target is seen while one set is wholly in the cone, and a
set outside it gets the bearings of its true points, as the image pipeline predicts an unseen
marker through the pad plane from a seen one (exact for a flat pad). `in_view` says which sets
were in the cone at the last observation.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence

from offboard.frames import euler_to_quat, quat_to_rot
from offboard.types import Quat, Vec3


class SimCamera:
    """A seeded spherical camera looking at fixed NED target points."""

    def __init__(self, points_ned_m: Sequence[Vec3], mount_rpy_deg: Vec3 = (0.0, 0.0, 0.0),
                 fov_deg: float = 120.0, noise_rad: float = 0.0, seed: int = 0,
                 sets: Sequence[Sequence[int]] | None = None):
        self.sets = tuple(tuple(int(i) for i in g) for g in sets) if sets else None
        self.in_view: tuple[bool, ...] = ()
        self.points_ned_m = tuple(tuple(float(c) for c in p) for p in points_ned_m)
        r, p, y = (math.radians(a) for a in mount_rpy_deg)
        self.R_bc = quat_to_rot(euler_to_quat(r, p, y))
        # optical axis (camera +z) in the body frame
        self.axis_frd = (self.R_bc[2], self.R_bc[5], self.R_bc[8])
        self.cos_half_fov = math.cos(math.radians(min(fov_deg, 360.0)) / 2.0) if fov_deg < 360.0 else -1.0
        self.noise_rad = noise_rad
        self._rng = random.Random(seed)

    def observe(self, pos_ned_m: Vec3, q_wxyz: Quat) -> tuple[Vec3, ...] | None:
        """Body-frame bearings of every target point, or None when any is out of view."""
        # hot path (every tick of every points-camera flight): locals hoisted, the same float
        # operations in the same order, the same RNG draws (three gauss per point, in order)
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = quat_to_rot(q_wxyz)
        ax, ay, az = self.axis_frd
        pn, pe, pd = pos_ned_m[0], pos_ned_m[1], pos_ned_m[2]
        cos_half_fov = self.cos_half_fov
        out = []
        outside = set()
        sets = self.sets
        sigma = self.noise_rad
        sqrt = math.sqrt
        g = self._rng.gauss
        for k, P in enumerate(self.points_ned_m):
            dn, de, dd = P[0] - pn, P[1] - pe, P[2] - pd
            bx = r0 * dn + r3 * de + r6 * dd
            by = r1 * dn + r4 * de + r7 * dd
            bz = r2 * dn + r5 * de + r8 * dd
            r = sqrt(bx * bx + by * by + bz * bz)
            if r < 1e-6:
                return None
            bx, by, bz = bx / r, by / r, bz / r
            if bx * ax + by * ay + bz * az < cos_half_fov:
                if sets is None:
                    return None
                outside.add(k)
            if sigma > 0.0:
                bx, by, bz = bx + sigma * g(0, 1), by + sigma * g(0, 1), bz + sigma * g(0, 1)
                n = sqrt(bx * bx + by * by + bz * bz)
                bx, by, bz = bx / n, by / n, bz / n
            out.append((bx, by, bz))
        if sets is not None:
            self.in_view = tuple(not outside.intersection(g) for g in sets)
            if not any(self.in_view):
                return None
        return tuple(out)
