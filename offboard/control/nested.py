"""A nested target: the centroid feature moves from a big marker's points (outer) to a small
marker's inside it (inner) as the outer points near the edge of the view, without a jump
(DERIVATION.md section 10).

The target points are the outer points, then the inner ones (TargetParams.points_ned_m).
The weights are blended, alpha(sigma) = (1 - sigma) alpha_outer + sigma alpha_inner, and so is
the goal, s*(sigma) = sum alpha_i(sigma) pbar*_i, with the desired bearings pbar*_i of every
point from the same desired camera position. sigma = 10 r^3 - 15 r^4 + 6 r^5 of a ramp r that
runs to 1 at 1 / blend_s once an outer point's bearing is switch_angle off the optical axis,
and back to 0 once every outer point is within the release angle (a climb). r is a state:
noise in the bearings moves the trigger, never sigma itself.

Pure: floats in, floats out; never raises per tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from offboard.control.features import desired_bearings_ned
from offboard.types import Vec3

RELEASE_MARGIN_DEG = 5.0   # hysteresis: a vehicle swaying about the trigger does not flip-flop


@dataclass(frozen=True, slots=True)
class NestedParams:
    """outer / inner: indices of the big and the small marker's points in the target's points.
    alpha_outer / alpha_inner: each set's weights (the feature of that set alone).
    switch_angle_deg: an outer bearing this far off the optical axis starts the blend to the
    inner points; blend_s: its length (s; 0: at once)."""

    outer: tuple[int, ...]
    inner: tuple[int, ...]
    alpha_outer: tuple[float, ...]
    alpha_inner: tuple[float, ...]
    switch_angle_deg: float = 30.0
    blend_s: float = 1.0


def smoothstep5(r: float) -> float:
    """sigma(r) = 10 r^3 - 15 r^4 + 6 r^5 on [0, 1] (clamped): zero first and second
    derivatives at both ends."""
    if not r > 0.0:
        return 0.0
    if r >= 1.0:
        return 1.0
    return r * r * r * (10.0 - 15.0 * r + 6.0 * r * r)


def blended_weights(p: NestedParams, n_points: int, sigma: float) -> tuple[float, ...]:
    """alpha_i(sigma) over every target point (outer and inner, in target order)."""
    w = [0.0] * n_points
    for i, a in zip(p.outer, p.alpha_outer):
        w[i] += (1.0 - sigma) * a
    for i, a in zip(p.inner, p.alpha_inner):
        w[i] += sigma * a
    return tuple(w)


def lateral_q_trace(points_ned_m: Sequence[Vec3], weights: Sequence[float], cam_ned_m: Vec3, axis_ned: Vec3) -> float:
    """trace of Q = sum alpha_i (I - p_i p_i^T) / r_i across the optical axis, at a camera
    position (m, NED): the lateral stiffness the feature gives."""
    ax, ay, az = axis_ned
    tr = 0.0
    for P, a in zip(points_ned_m, weights):
        d = (P[0] - cam_ned_m[0], P[1] - cam_ned_m[1], P[2] - cam_ned_m[2])
        r = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        c = (d[0] * ax + d[1] * ay + d[2] * az) / r
        # trace((I - a a^T)(I - p p^T)) = 3 - 1 - 1 + (p . a)^2
        tr += a * (1.0 + c * c) / r
    return tr


def switch_camera_position(outer_ned_m: Sequence[Vec3], switch_angle_deg: float, axis_ned: Vec3 = (0.0, 0.0, 1.0)) -> Vec3:
    """The camera on the outer points' axis at the distance where the farthest outer point is
    switch_angle off the optical axis (where the blend starts in a vertical descent)."""
    n = len(outer_ned_m)
    c = tuple(sum(p[k] for p in outer_ned_m) / n for k in range(3))
    rho = 0.0
    for p in outer_ned_m:
        d = (p[0] - c[0], p[1] - c[1], p[2] - c[2])
        along = d[0] * axis_ned[0] + d[1] * axis_ned[1] + d[2] * axis_ned[2]
        rho = max(rho, math.sqrt(max(0.0, d[0] ** 2 + d[1] ** 2 + d[2] ** 2 - along * along)))
    h = rho / math.tan(math.radians(switch_angle_deg))
    return (c[0] - h * axis_ned[0], c[1] - h * axis_ned[1], c[2] - h * axis_ned[2])


def matched_inner_weights(outer_ned_m: Sequence[Vec3], alpha_outer: Sequence[float], inner_ned_m: Sequence[Vec3],
                          switch_angle_deg: float, axis_ned: Vec3 = (0.0, 0.0, 1.0)) -> tuple[float, ...]:
    """Equal inner weights that give the inner points the outer points' lateral Q where the
    blend starts: then both features see a position error alike (delta1 ~ Q e to first
    order), and the blend moves delta1 by second order only (DERIVATION.md section 10)."""
    cam = switch_camera_position(outer_ned_m, switch_angle_deg, axis_ned)
    t_out = lateral_q_trace(outer_ned_m, alpha_outer, cam, axis_ned)
    t_in = lateral_q_trace(inner_ned_m, (1.0,) * len(inner_ned_m), cam, axis_ned)
    return (t_out / t_in,) * len(inner_ned_m)


class NestedSwitch:
    """The blend state of one servo: weights and goal centroid per step (module docstring)."""

    def __init__(self, p: NestedParams, points_ned_m: Sequence[Vec3], desired_pos_ned_m: Vec3,
                 axis_frd: Vec3 = (0.0, 0.0, 1.0)):
        self.p = p
        self.points_ned_m = tuple(tuple(float(c) for c in q) for q in points_ned_m)
        self.axis_frd = axis_frd
        self._cos_switch = math.cos(math.radians(p.switch_angle_deg))
        self._cos_release = math.cos(math.radians(max(0.0, p.switch_angle_deg - RELEASE_MARGIN_DEG)))
        self.set_desired(desired_pos_ned_m)
        self.reset()

    def reset(self) -> None:
        """A new servo: the first update() places the ramp where the view puts it."""
        self.r = None
        self.t_s: float | None = None
        self.toward = 0.0
        self.sigma = 0.0

    def set_desired(self, desired_pos_ned_m: Vec3) -> None:
        """The desired camera position (m, NED, about the target centre): both sets' desired
        bearings follow it (a descent moves it)."""
        self.pbar_ned = desired_bearings_ned(self.points_ned_m, tuple(desired_pos_ned_m))

    def outer_cos(self, bearings_frd: Sequence[Vec3]) -> float:
        """cos of the largest angle of an outer point's bearing off the optical axis."""
        ax, ay, az = self.axis_frd
        return min(bearings_frd[i][0] * ax + bearings_frd[i][1] * ay + bearings_frd[i][2] * az for i in self.p.outer)

    def update(self, t_s: float, bearings_frd: Sequence[Vec3]) -> tuple[tuple[float, ...], Vec3]:
        """(alpha_i, s* in NED) for this step, the ramp advanced to t_s."""
        c = self.outer_cos(bearings_frd)
        if c <= self._cos_switch:
            self.toward = 1.0
        elif c >= self._cos_release:
            self.toward = 0.0
        if self.r is None:
            self.r = self.toward   # engaged already past the trigger: the inner feature at once
        else:
            dt = t_s - self.t_s if self.t_s is not None else 0.0
            dt = dt if dt > 0.0 else 0.0
            step = dt / self.p.blend_s if self.p.blend_s > 0.0 else 1.0
            if self.toward > self.r:
                self.r = min(self.toward, self.r + step)
            elif self.toward < self.r:
                self.r = max(self.toward, self.r - step)
        self.t_s = t_s
        self.sigma = smoothstep5(self.r)
        w = blended_weights(self.p, len(self.points_ned_m), self.sigma)
        s = [0.0, 0.0, 0.0]
        for a, pb in zip(w, self.pbar_ned):
            s[0] += a * pb[0]
            s[1] += a * pb[1]
            s[2] += a * pb[2]
        return w, (s[0], s[1], s[2])

    def weighted_bearings(self, bearings_frd: Sequence[Vec3], weights: Sequence[float]) -> tuple[Vec3, ...]:
        """The bearings the feature uses now (weight > 0): what the view limit must keep in view."""
        return tuple(b for b, a in zip(bearings_frd, weights) if a > 0.0)
