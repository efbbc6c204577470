"""A virtual camera: bearings of known target points from a pose. Pure, no I/O.

Used by replay (`offboard replay --camera virtual`) and by the runtime (`offboard fly
--camera virtual`) when the position estimate stands in for a camera.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from offboard.frames import euler_to_quat, quat_to_rot
from offboard.types import Quat, Vec3


def mount_rotation(mount_rpy_deg: Sequence[float]):
    """Camera -> body rotation (9-tuple, row-major) from the mount's roll, pitch, yaw (deg)."""
    r, p, y = (math.radians(float(a)) for a in mount_rpy_deg)
    return quat_to_rot(euler_to_quat(r, p, y))


def virtual_bearings(points_ned_m: Sequence[Vec3], pos_ned_m: Vec3 | None, q_wxyz: Quat,
                     fov_deg: float, mount_rpy_deg: Sequence[float] = (0.0, 0.0, 0.0),
                     sets: Sequence[Sequence[int]] | None = None) -> tuple[Vec3, ...] | None:
    """Unit bearings (body FRD) of target points given in NED (m, absolute: target centre plus
    the configured offsets), seen from a camera at pos_ned_m with attitude q_wxyz (FRD->NED).

    The camera's optical axis is the mount rotation applied to body +z (zero mount: straight
    down). A point is visible when its angle from the optical axis is at most fov_deg / 2.
    Returns None when any point is out of view or at zero range, or the pose is missing or
    non-finite: the law needs every point, in order, or none. sets (a nested pad: the point
    indices of each marker): seen while one set is wholly in view; a set out of view gets its
    points' bearings from the pose, as the image pipeline predicts an unseen marker through
    the pad plane (sitl/camera.py does the same from truth).
    """
    if pos_ned_m is None:
        return None
    w, x, y, z = q_wxyz
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(n) and n > 1e-9) or not all(math.isfinite(c) for c in pos_ned_m):
        return None
    R = quat_to_rot((w / n, x / n, y / n, z / n))
    M = mount_rotation(mount_rpy_deg)
    ax, ay, az = M[2], M[5], M[8]  # optical axis in the body frame: M @ (0, 0, 1)
    cos_half = math.cos(math.radians(min(float(fov_deg), 360.0)) / 2.0)
    px, py, pz = pos_ned_m
    out = []
    outside = set()
    for k, p in enumerate(points_ned_m):
        dn, de, dd = p[0] - px, p[1] - py, p[2] - pz
        # R^T d: the relative position in the body frame
        bx = R[0] * dn + R[3] * de + R[6] * dd
        by = R[1] * dn + R[4] * de + R[7] * dd
        bz = R[2] * dn + R[5] * de + R[8] * dd
        r = math.sqrt(bx * bx + by * by + bz * bz)
        if not r > 1e-9:
            return None
        bx, by, bz = bx / r, by / r, bz / r
        if fov_deg < 360.0 and bx * ax + by * ay + bz * az < cos_half:
            if not sets:
                return None
            outside.add(k)
        out.append((bx, by, bz))
    if sets and all(outside.intersection(g) for g in sets):
        return None
    return tuple(out)


def target_points_ned(target_ned_m: Vec3, offsets_m: Sequence[Sequence[float]]) -> tuple[Vec3, ...]:
    """Absolute NED positions of the target points: centre plus each configured offset."""
    return tuple((target_ned_m[0] + o[0], target_ned_m[1] + o[1], target_ned_m[2] + o[2]) for o in offsets_m)


def image_coordinates(bearing_frd: Vec3, mount_rpy_deg: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[float, float] | None:
    """Normalised pinhole image coordinates (x/z, y/z in the camera frame) of a body bearing;
    None behind the camera. For plots of the target's image trajectory."""
    M = mount_rotation(mount_rpy_deg)
    bx, by, bz = bearing_frd
    cx = M[0] * bx + M[3] * by + M[6] * bz  # M^T b: body -> camera
    cy = M[1] * bx + M[4] * by + M[7] * bz
    cz = M[2] * bx + M[5] * by + M[8] * bz
    if cz <= 1e-6:
        return None
    return (cx / cz, cy / cz)
