"""Teach by showing: the bearings seen at the current pose become the desired bearings.

The law holds the desired bearings p*_i fixed in NED, so teaching stores
p*_i = R(q) p_i (body bearings rotated by the attitude of the same moment), averaged over a
window of samples (each renormalised). The camera position these bearings mean relative to
the target centre is solved by least squares: c = (sum A_i)^-1 sum A_i P_i with
A_i = I - p*_i p*_i^T and P_i the configured target points (exact for noise-free bearings).

The result is written as a TOML fragment of the config's [desired] section:

    [desired]
    position_m = [n, e, d]                # understood by today's config
    bearings_ned = [[x, y, z], ...]       # the taught bearings themselves (target point order)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from offboard.errors import ConfigError
from offboard.frames import quat_to_rot


@dataclass(frozen=True)
class Taught:
    bearings_ned: tuple          # unit vectors, target point order
    position_m: tuple            # camera relative to the target centre, NED (m)
    samples: int
    t_s: float | None            # time of the newest sample used (s, the samples' clock)
    residual_rad: float          # largest angle between a taught bearing and the solved position's


def inertial_bearings(bearings_frd: Sequence[Sequence[float]], q_wxyz: Sequence[float]) -> np.ndarray:
    """R(q) p_i: body bearings into NED with the attitude of the same moment (Nx3)."""
    R = np.array(quat_to_rot(tuple(q_wxyz)), dtype=float).reshape(3, 3)
    b = np.asarray(bearings_frd, dtype=float).reshape(-1, 3)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return b @ R.T


def solve_centre(points_m: Sequence[Sequence[float]], bearings_ned: np.ndarray) -> np.ndarray:
    """Camera position (NED, m, relative to the target centre) that sees the target points
    along bearings_ned, least squares. ConfigError for fewer than 2 pairs or (nearly)
    parallel bearings."""
    P = np.asarray(points_m, dtype=float).reshape(-1, 3)
    B = np.asarray(bearings_ned, dtype=float).reshape(-1, 3)
    if P.shape != B.shape or P.shape[0] < 2:
        raise ConfigError(f"{B.shape[0]} bearings for {P.shape[0]} target points: at least 2, one per point")
    A_sum = np.zeros((3, 3))
    rhs = np.zeros(3)
    for p, b in zip(P, B):
        A = np.eye(3) - np.outer(b, b)
        A_sum += A
        rhs += A @ p
    if np.linalg.cond(A_sum) > 1e10:
        raise ConfigError("the taught bearings are (nearly) parallel: the position is not determined")
    return np.linalg.solve(A_sum, rhs)


def solve_position(points_m: Sequence[Sequence[float]], bearings_ned: np.ndarray) -> tuple[np.ndarray, float]:
    """Camera position (NED, relative to the target centre) that sees the target points along
    bearings_ned, least squares; and the largest angular residual (rad)."""
    c = solve_centre(points_m, bearings_ned)
    P = np.asarray(points_m, dtype=float).reshape(-1, 3)
    B = np.asarray(bearings_ned, dtype=float).reshape(-1, 3)
    res = 0.0
    for p, b in zip(P, B):
        d = p - c
        res = max(res, math.atan2(float(np.linalg.norm(np.cross(d, b))), float(d @ b)))
    return c, res


def _captured(sample) -> np.ndarray | None:
    """The frame's own NED bearings at its capture time (Observation.bearings_capture), when
    every point was measured: bearings_frd are moved over the camera's latency by a velocity
    estimate, and teaching must record where the camera saw the target, not that guess."""
    cap = getattr(sample, "bearings_capture", None)
    if cap is None or any(b is None for b in cap[1]):
        return None
    return np.asarray(cap[1], dtype=float).reshape(-1, 3)


def teach(samples: Iterable, points_m: Sequence[Sequence[float]]) -> Taught:
    """samples: objects with q_wxyz, bearings_frd (None skipped) and t_s (e.g. Observations).
    Averages R(q) p_i over all samples given. Raises ConfigError when none saw the target."""
    acc = None
    n = 0
    t_last = None
    for s in samples:
        b = getattr(s, "bearings_frd", None)
        if b is None:
            continue
        if len(b) != len(points_m):
            raise ConfigError(f"samples have {len(b)} bearings but the target has {len(points_m)} points")
        ned = _captured(s)
        if ned is None:
            ned = inertial_bearings(b, s.q_wxyz)
        if not np.all(np.isfinite(ned)):
            continue
        acc = ned if acc is None else acc + ned
        n += 1
        t_last = getattr(s, "t_s", None)
    if acc is None:
        raise ConfigError("no sample saw the target: nothing to teach (is the target in view?)")
    mean = acc / np.linalg.norm(acc, axis=1, keepdims=True)
    c, res = solve_position(points_m, mean)
    return Taught(tuple(tuple(float(x) for x in r) for r in mean), tuple(float(x) for x in c), n, t_last, res)


def fragment(t: Taught, source: str = "", bearings: bool = True) -> str:
    """The TOML fragment for the [desired] section (position_m always; bearings_ned unless
    bearings=False, for configs that do not know the key yet)."""
    lines = [f"# taught by showing{(' from ' + source) if source else ''}: {t.samples} sample(s)"
             + (f", newest at t = {t.t_s:.3f} s" if t.t_s is not None else ""),
             f"# largest bearing residual of the solved position: {math.degrees(t.residual_rad):.3f} deg",
             "[desired]",
             "# camera position relative to the target centre these bearings mean; m, NED",
             "position_m = [" + ", ".join(f"{x:.4f}" for x in t.position_m) + "]"]
    if bearings:
        lines += ["# desired bearings p*_i held fixed in NED (unit vectors, target point order)",
                  "bearings_ned = [" + ", ".join("[" + ", ".join(f"{x:.6f}" for x in b) + "]" for b in t.bearings_ned) + "]"]
    return "\n".join(lines) + "\n"
