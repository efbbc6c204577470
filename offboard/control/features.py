"""Spherical image features: bearings, desired bearings, centroid error and bounds on Q
(offboard/control/DERIVATION.md section 2: the paper's eqs. 5-10).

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
        raise _geometry_error(ROLE_POINTS, "target has no points: at least one is needed")
    for i, p in enumerate(points_ned_m):
        if not _finite3(p):
            raise _geometry_error(ROLE_POINTS, f"target point {i} = {p!r} is not a finite 3-vector")
    if len(weights) != len(points_ned_m):
        raise _geometry_error(ROLE_WEIGHTS, f"{len(weights)} weights for {len(points_ned_m)} target points")
    if any((not math.isfinite(w)) or w < 0 for w in weights):
        raise _geometry_error(ROLE_WEIGHTS, f"target weights must be finite and >= 0, got {list(weights)!r}")
    if sum(weights) <= 0:
        raise _geometry_error(ROLE_WEIGHTS, "target weights are all zero: the centroid error would be empty")
    for i in range(len(points_ned_m)):
        for j in range(i):
            d = math.dist(points_ned_m[i], points_ned_m[j])
            if d < 1e-6:
                raise _geometry_error(ROLE_POINTS, f"target points {j} and {i} coincide")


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


# --- the desired view -------------------------------------------------------------------
# Which parameter a GeometryError comes from; the config layer maps these to its keys.
ROLE_POINTS, ROLE_WEIGHTS, ROLE_DESIRED = "points", "weights", "desired"
Q_CONDITION_MIN = 1e-3       # smallest lam_min / lam_max of Q at the desired pose


def _geometry_error(role: str, message: str) -> GeometryError:
    exc = GeometryError(message)
    exc.role = role  # type: ignore[attr-defined]
    return exc


def _sub(a: Sequence[float], b: Sequence[float]) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Sequence[float], b: Sequence[float]) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def target_normal(points_ned_m: Sequence[Sequence[float]]) -> Vec3 | None:
    """Unit normal (NED, sign arbitrary) of a planar target, or None when the points do not
    span a plane (fewer than 3, collinear) or do not lie in one (3-D targets)."""
    if len(points_ned_m) < 3:
        return None
    p0 = points_ned_m[0]
    size = max(math.dist(p, p0) for p in points_ned_m)
    best, nbest = None, 0.0
    for i in range(1, len(points_ned_m)):
        for j in range(i + 1, len(points_ned_m)):
            c = _cross(_sub(points_ned_m[i], p0), _sub(points_ned_m[j], p0))
            nc = math.sqrt(_dot(c, c))
            if nc > nbest:
                best, nbest = c, nc
    if best is None or nbest < 1e-6 * size * size:
        return None
    n = (best[0] / nbest, best[1] / nbest, best[2] / nbest)
    if any(abs(_dot(_sub(p, p0), n)) > 1e-6 * max(size, 1e-9) for p in points_ned_m):
        return None
    return n


def validate_view(points_ned_m: Sequence[Vec3], weights: Sequence[float], desired_pos_ned_m: Vec3,
                  optical_axis_ned: Vec3 = (0.0, 0.0, 1.0), fov_deg: float = 360.0) -> None:
    """Reject a desired pose the servo cannot reach or hold (GeometryError with .role):

    - a planar target seen edge-on, or from its invisible side: the desired camera must be on
      the side of the target plane its optical axis faces (above a ground target for a
      downward camera); a target plane containing the optical axis is judged by the FOV alone;
    - a target point behind the camera or outside its field of view at the desired pose, the
      vehicle level there (its equilibrium) with the optical axis along optical_axis_ned;
    - Q at the desired pose singular (every point on one line of sight, e.g. a single point):
      the position along that line cannot be observed, and Theorem 1 needs lam_min > 0.
    """
    validate_target(points_ned_m, weights)
    if not _finite3(desired_pos_ned_m):
        raise _geometry_error(ROLE_DESIRED, f"desired position {desired_pos_ned_m!r} is not a finite 3-vector")
    d = bearing(optical_axis_ned)
    total = sum(weights)
    centre = tuple(sum(a * p[i] for a, p in zip(weights, points_ned_m)) / total for i in range(3))
    n = target_normal(points_ned_m)
    if n is not None:
        size = max(math.dist(p, centre) for p in points_ned_m)
        h = _dot(_sub(desired_pos_ned_m, centre), n)
        if abs(h) < 1e-3 * size:
            raise _geometry_error(ROLE_DESIRED, "the desired camera position lies in the target plane: "
                                  "the target would be seen edge-on")
        facing = _dot(d, n)
        if abs(facing) > 1e-6 and h * facing > 0.0:
            raise _geometry_error(ROLE_DESIRED, "the desired camera position is on the invisible side of the "
                                  "target plane (for a downward camera: below the target); the camera must "
                                  "look at the target's face")
    cos_half = math.cos(math.radians(fov_deg) / 2.0) if fov_deg < 360.0 else -1.0
    for i, p in enumerate(points_ned_m):
        rel = _sub(p, desired_pos_ned_m)
        r = math.sqrt(_dot(rel, rel))
        if r < 1e-9:
            raise _geometry_error(ROLE_DESIRED, f"the desired camera position coincides with target point {i}")
        c = _dot(rel, d) / r
        if c < cos_half or (fov_deg <= 180.0 and c <= 0.0):
            off = math.degrees(math.acos(max(-1.0, min(1.0, c))))
            raise _geometry_error(ROLE_DESIRED, f"target point {i} is {off:.0f} deg off the optical axis at the "
                                  f"desired pose, outside the camera's field of view ({fov_deg:g} deg)")
    # Q = sum alpha_i (I - p p^T) / r_i at the desired pose: its smallest eigenvalue, from the
    # 3x3 symmetric matrix's characteristic polynomial (no numpy in the per-config path)
    Q = [[0.0] * 3 for _ in range(3)]
    for a, p in zip(weights, points_ned_m):
        rel = _sub(p, desired_pos_ned_m)
        r = math.sqrt(_dot(rel, rel))
        b = (rel[0] / r, rel[1] / r, rel[2] / r)
        for i in range(3):
            for j in range(3):
                Q[i][j] += a * ((1.0 if i == j else 0.0) - b[i] * b[j]) / r
    lo, hi = _sym3_eig_bounds(Q)
    if not hi > 0.0 or lo < Q_CONDITION_MIN * hi:
        raise _geometry_error(ROLE_POINTS, "every target point lies on one line of sight from the desired "
                              "position (Q is singular there): the distance along it cannot be observed; "
                              "use points off that line")


def _sym3_eig_bounds(A: list[list[float]]) -> tuple[float, float]:
    """Smallest and largest eigenvalue of a symmetric 3x3 matrix (closed form)."""
    p1 = A[0][1] ** 2 + A[0][2] ** 2 + A[1][2] ** 2
    q = (A[0][0] + A[1][1] + A[2][2]) / 3.0
    if p1 < 1e-30:
        ev = sorted((A[0][0], A[1][1], A[2][2]))
        return ev[0], ev[2]
    p2 = (A[0][0] - q) ** 2 + (A[1][1] - q) ** 2 + (A[2][2] - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    B = [[(A[i][j] - (q if i == j else 0.0)) / p for j in range(3)] for i in range(3)]
    detB = (B[0][0] * (B[1][1] * B[2][2] - B[1][2] * B[2][1]) - B[0][1] * (B[1][0] * B[2][2] - B[1][2] * B[2][0])
            + B[0][2] * (B[1][0] * B[2][1] - B[1][1] * B[2][0]))
    phi = math.acos(max(-1.0, min(1.0, detB / 2.0))) / 3.0
    e1 = q + 2.0 * p * math.cos(phi)
    e3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return e3, e1
