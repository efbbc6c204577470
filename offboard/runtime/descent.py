"""The landing's descent: the height profile, the feature scaling along it, and the gain check
at every height (offboard/control/DERIVATION.md section 11).

Heights are of the camera above the pad surface (m; the target points lie in that surface, the
target centre at height 0, so the desired NED down coordinate is -h). Pure: plain floats, no
clock; the phase that flies it is landing.py.

- Profile: from the servo's desired height h0 the desired height falls at
  v(h) = clamp(k (h - h_rest), v_min, v_max) with the clamp's corners rounded (a quintic
  smoothstep of the same argument), blended in from rest over ramp_s, down to end_height_m
  below the surface, where it stops. Rounded corners and the blend keep the reference twice
  continuously differentiable, so the moving goal is a bounded input to the law.
- Scaling: Q grows as the camera nears the pad (Q = sum alpha_i pi_i / r_i), and its vertical
  eigenvalue outgrows the lateral ones. The feature is scaled in NED by
  A(h) = diag(a_n, a_e, a_d), a_j = A0_jj Q0_jj / Q(h)_jj (Q at the nominal pose, 0 = h0,
  A0 = the configured conditioning), so the law sees A(h) Q(h) with the nominal eigenvalues it
  has at h0, where check-gains approved the gains.
- Check: at each height, the Q bounds of the band around the nominal pose (the depth bounds
  scaled with the range to the farthest point), scaled by A(h), must pass every check of
  `check_gains`; `check_profile` returns one report per height.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from offboard.control.features import desired_bearings_ned
from offboard.control.nested import smoothstep5
from offboard.types import Vec3

CHECK_HEIGHTS = 12           # heights the gain check visits, geometrically spaced
CHECK_FLOOR_M = 0.05         # the check stops this far above the resting height (edge-on below)


@dataclass(frozen=True, slots=True)
class ProfileParams:
    """The descent (m, m/s, s): start_height_m h0 (the servo's desired height), gain_1_s k,
    min/max speed, ramp_s, end_height_m (below the surface: the goal presses the vehicle onto
    the pad), rest_height_m (camera above the pad at rest)."""

    start_height_m: float
    gain_1_s: float
    min_speed_m_s: float
    max_speed_m_s: float
    ramp_s: float
    end_height_m: float
    rest_height_m: float = 0.0


def descent_speed(p: ProfileParams, h_m: float) -> float:
    """v(h) (m/s, down positive): clamp(k (h - h_rest), v_min, v_max), corners rounded."""
    span = p.max_speed_m_s - p.min_speed_m_s
    if not span > 0.0:
        return p.min_speed_m_s
    x = (p.gain_1_s * (h_m - p.rest_height_m) - p.min_speed_m_s) / span
    return p.min_speed_m_s + span * smoothstep5(x)


class Profile:
    """The desired height along the descent: `advance(dt_s)` moves it on, `height_m` reads it.
    `direction` -1 climbs back (the climb-to-re-acquire failsafe) at the same speed law."""

    __slots__ = ("p", "height_m", "t_s", "direction")

    def __init__(self, p: ProfileParams):
        self.p = p
        self.height_m = p.start_height_m
        self.t_s = 0.0
        self.direction = 1

    @property
    def finished(self) -> bool:
        """The height has reached the profile's end (it stays there)."""
        return self.height_m <= self.p.end_height_m

    def speed_m_s(self) -> float:
        """The current descent speed (m/s, down positive; negative while climbing)."""
        v = descent_speed(self.p, self.height_m) * smoothstep5(self.t_s / self.p.ramp_s if self.p.ramp_s > 0 else 1.0)
        return self.direction * v

    def advance(self, dt_s: float) -> float:
        """Move on by dt_s (s; a non-finite or negative step counts as none); the new height."""
        if not dt_s > 0.0 or not math.isfinite(dt_s):
            return self.height_m
        self.t_s += dt_s
        h = self.height_m - self.speed_m_s() * dt_s
        self.height_m = min(max(h, self.p.end_height_m), self.p.start_height_m)
        return self.height_m

    def restart_ramp(self, direction: int) -> None:
        """Turn (1: descend, -1: climb), blending the speed in again from zero."""
        self.direction = 1 if direction >= 0 else -1
        self.t_s = 0.0


def nominal_q_diag(points_ned_m, weights, pos_ned_m: Vec3) -> Vec3:
    """The diagonal of Q = sum alpha_i (I - p_i p_i^T) / r_i (NED) at a camera position."""
    qn = qe = qd = 0.0
    for P, a in zip(points_ned_m, weights):
        d = (P[0] - pos_ned_m[0], P[1] - pos_ned_m[1], P[2] - pos_ned_m[2])
        r = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if not r > 1e-9:
            continue
        qn += a * (1.0 - (d[0] / r) ** 2) / r
        qe += a * (1.0 - (d[1] / r) ** 2) / r
        qd += a * (1.0 - (d[2] / r) ** 2) / r
    return qn, qe, qd


class FeatureScaling:
    """A(h) and the goal centroid s*(h) for a target and a desired lateral position.
    base_cond: the configured conditioning (1, 1, depth_gain), or (1, 1, 1) for the plain centroid."""

    __slots__ = ("points", "weights", "north_m", "east_m", "q0", "base")

    def __init__(self, points_ned_m, weights, desired_pos_ned_m: Vec3, base_cond: Vec3):
        self.points = tuple(tuple(p) for p in points_ned_m)
        self.weights = tuple(weights)
        self.north_m, self.east_m = desired_pos_ned_m[0], desired_pos_ned_m[1]
        self.q0 = nominal_q_diag(self.points, self.weights, desired_pos_ned_m)
        self.base = base_cond

    def pose(self, h_m: float) -> Vec3:
        """The desired camera position (NED, m, about the target centre) at height h."""
        return (self.north_m, self.east_m, -h_m)

    def cond(self, h_m: float) -> Vec3:
        """A(h)'s diagonal (NED): a_j = A0_jj Q0_jj / Q(h)_jj."""
        q = nominal_q_diag(self.points, self.weights, self.pose(h_m))
        return tuple(b * q0 / qh if qh > 1e-12 else b for b, q0, qh in zip(self.base, self.q0, q))  # type: ignore[return-value]

    def goal_centroid(self, h_m: float) -> Vec3:
        """s*(h) = sum alpha_i pbar*_i (NED) from the desired pose at height h."""
        pbar = desired_bearings_ned(self.points, self.pose(h_m))
        return tuple(sum(a * p[i] for a, p in zip(self.weights, pbar)) for i in range(3))  # type: ignore[return-value]

    def view_floor_m(self, fov_deg: float) -> float:
        """The height (m) below which a camera of this full field of view (cone, optical axis
        down) at the desired lateral position cannot see every target point: 0 for 180 deg
        and more."""
        half = math.radians(fov_deg) / 2.0
        if half >= math.pi / 2.0:
            return 0.0
        rho = max(math.hypot(P[0] - self.north_m, P[1] - self.east_m) for P in self.points)
        return rho / math.tan(half)

    def farthest_range_m(self, h_m: float) -> float:
        """Range from the desired pose at height h to the farthest target point (m)."""
        c = self.pose(h_m)
        return max(math.dist(P, c) for P in self.points)


def check_heights(p: ProfileParams) -> list[float]:
    """The heights the gain check visits: from h0 down to CHECK_FLOOR_M above the rest height."""
    lo = p.rest_height_m + CHECK_FLOOR_M
    hi = p.start_height_m
    if not hi > lo:
        return [hi]
    return [hi * (lo / hi) ** (i / (CHECK_HEIGHTS - 1)) for i in range(CHECK_HEIGHTS)]


def check_profile(gain_params, p: ProfileParams) -> list[tuple[float, object]]:
    """One gain report (offboard.control.gains.check_gains) per height of `check_heights`:
    the law as it flies there, with Q(h) scaled by A(h). gain_params: GainCheckParams.

    A(h) = a_l diag(1, 1, a_d / a_l) is checked as a geometry scaled by 1 / a_l (Q of a
    geometry scaled by s is Q / s, the bearings unchanged) with the conditioning a_d / a_l,
    and the depth band scaled with the range to the farthest point. The camera's view is not
    required here (fov 360): below it the law flies on the estimate (landing.py)."""
    from offboard.control.gains import check_gains

    g = gain_params
    t = g.target
    base = (1.0, 1.0, g.law.depth_gain) if g.law.feature == "conditioned" else (1.0, 1.0, 1.0)
    fs = FeatureScaling(t.points_ned_m, t.weights, t.desired_pos_ned_m, base)
    r0 = fs.farthest_range_m(p.start_height_m)
    out = []
    for h in check_heights(p):
        a = fs.cond(h)
        a_l = 0.5 * (a[0] + a[1])
        band = fs.farthest_range_m(h) / r0 / a_l
        scaled = dataclasses.replace(
            t, points_ned_m=tuple(tuple(c / a_l for c in P) for P in t.points_ned_m),
            desired_pos_ned_m=tuple(c / a_l for c in fs.pose(h)), fov_deg=360.0)
        law = dataclasses.replace(g.law, feature="conditioned", depth_gain=a[2] / a_l)
        gh = dataclasses.replace(g, law=law, target=scaled, depth_min_m=g.depth_min_m * band,
                                 depth_max_m=g.depth_max_m * band)
        out.append((h, check_gains(gh)))
    return out
