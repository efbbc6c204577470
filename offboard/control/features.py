"""Spherical image features: bearings, desired bearings, centroid error and bounds on Q.

Frames: bearings of the target points are unit vectors in the body frame (FRD); desired
bearings are held in NED (the paper's choice: fixed in the inertial frame) and rotated into
the body frame by R^T at each step. Q = sum_i alpha_i (I - p_i p_i^T) / r_i is never known
on line; only bounds lam_min I < Q < lam_max I from depth bounds are needed by the gains.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from offboard.errors import GeometryError
from offboard.types import Vec3


def _finite3(v: Sequence[float]) -> bool:
    return len(v) == 3 and all(isinstance(c, (int, float)) and math.isfinite(c) for c in v)


def bearing(point: Vec3) -> Vec3:
    """Unit bearing p = P / |P| of a point P (any frame). Raises GeometryError at the origin."""
    if not _finite3(point):
        raise GeometryError(f"point {point!r} is not a finite 3-vector")
    n = math.sqrt(point[0] ** 2 + point[1] ** 2 + point[2] ** 2)
    if n < 1e-9:
        raise GeometryError("a target point coincides with the camera centre (zero range)")
    return (point[0] / n, point[1] / n, point[2] / n)


def validate_target(points_ned_m: Sequence[Sequence[float]], weights: Sequence[float]) -> None:
    """Reject target geometry the law cannot use: no points, non-finite values, coincident
    points, or weights that are negative or all zero."""
    if len(points_ned_m) == 0:
        raise GeometryError("target has no points: at least one is needed")
    for i, p in enumerate(points_ned_m):
        if not _finite3(p):
            raise GeometryError(f"target point {i} = {p!r} is not a finite 3-vector")
    if len(weights) != len(points_ned_m):
        raise GeometryError(f"{len(weights)} weights for {len(points_ned_m)} target points")
    if any((not math.isfinite(w)) or w < 0 for w in weights):
        raise GeometryError(f"target weights must be finite and >= 0, got {list(weights)!r}")
    if sum(weights) <= 0:
        raise GeometryError("target weights are all zero: the centroid error would be empty")
    for i in range(len(points_ned_m)):
        for j in range(i):
            d = math.dist(points_ned_m[i], points_ned_m[j])
            if d < 1e-6:
                raise GeometryError(f"target points {j} and {i} coincide")


def desired_bearings_ned(points_ned_m: Sequence[Vec3], desired_pos_ned_m: Vec3) -> tuple[Vec3, ...]:
    """Bearings pbar*_i (NED) of the target points from the desired camera position."""
    out = []
    for p in points_ned_m:
        rel = (p[0] - desired_pos_ned_m[0], p[1] - desired_pos_ned_m[1], p[2] - desired_pos_ned_m[2])
        out.append(bearing(rel))
    return tuple(out)


def q_matrix(bearings: Sequence[Vec3], ranges_m: Sequence[float], weights: Sequence[float]):
    """Q = sum alpha_i (I - p_i p_i^T) / r_i as a numpy 3x3 (for checks and tests, not per tick)."""
    import numpy as np

    Q = np.zeros((3, 3))
    for p, r, a in zip(bearings, ranges_m, weights):
        pv = np.asarray(p, dtype=float)
        Q += a * (np.eye(3) - np.outer(pv, pv)) / r
    return Q
