"""Kinematic IBVS, as ViSP's drone example does it: image points of the pad in a virtual
level camera, their interaction matrix with an estimated depth, its pseudo-inverse and a gain
lambda -> camera velocity -> NED velocity + yaw-rate setpoints for the autopilot's velocity
controller (SET_POSITION_TARGET_LOCAL_NED velocity fields).

Frames: bearings come in the body frame FRD (camera = body, optical axis body +z). The
virtual camera is the body frame with roll and pitch removed (x north-of-heading = forward,
y right, z down), so a level image does not move when the vehicle tilts to accelerate (the
usual de-rotation for under-actuated vehicles). Normalised image point: (x, y) = (b_x, b_y) / b_z.
For a point at depth Z, with camera translational velocity v and yaw rate w_z (level frame):
    x' = -v_x / Z + x v_z / Z + y w_z,    y' = -v_y / Z + y v_z / Z - x w_z
(the 4-DOF rows of Chaumette & Hutchinson's point interaction matrix). Control:
    (v, w_z) = -lambda(|e|) L^+ (s - s*),
with L evaluated at the current points and the estimated depth Z_est (one value for every
point, from the configured depth bounds: only an estimate is available), and lambda ViSP's
vpAdaptiveGain form lambda(e) = (l0 - linf) exp(-slope |e| / (l0 - linf)) + linf.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from offboard.baselines.setpoints import Envelope, VelocitySetpoint, clamp_velocity
from offboard.frames import mat_vec, quat_to_euler, quat_to_rot
from offboard.types import Observation, Vec3


@dataclass(frozen=True, slots=True)
class IbvsParams:
    """depth_est_m: the depth used in L (m). lambda_0 / lambda_inf (1/s): gain at zero / large
    error; lambda_slope: its slope at zero (ViSP vpAdaptiveGain). envelope: setpoint limits."""

    depth_est_m: float = 2.0
    lambda_0: float = 1.2
    lambda_inf: float = 0.5
    lambda_slope: float = 30.0
    envelope: Envelope = Envelope()


def level_image_points(bearings_frd: Sequence[Vec3], q_wxyz: tuple) -> list[tuple[float, float]] | None:
    """Normalised image points (x, y) of the bearings in the virtual level camera; None when a
    point is at or above the horizon of that camera."""
    R = quat_to_rot(q_wxyz)
    ned = [mat_vec(R, b) for b in bearings_frd]
    return None if any(n[2] < 1e-3 for n in ned) else level_points_from_ned(ned, quat_to_euler(q_wxyz)[2])


def level_points_from_ned(bearings_ned: Sequence[Vec3], yaw_rad: float) -> list[tuple[float, float]]:
    """Normalised level-camera points of NED bearings at a heading (for desired features)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    out = []
    for n in bearings_ned:
        lx, ly, lz = c * n[0] + s * n[1], -s * n[0] + c * n[1], n[2]   # Rz(yaw)^T n
        out.append((lx / lz, ly / lz))
    return out


class KinematicIbvs:
    """Image-based visual servoing on point features -> velocity setpoints.

    desired_points: s*, the normalised level-camera points at the goal (taught: recorded there;
    metric: projected from the pad model at the desired pose)."""

    def __init__(self, desired_points: Sequence[tuple[float, float]], params: IbvsParams = IbvsParams()):
        self.p = params
        self.s_star = np.asarray(desired_points, dtype=float).reshape(-1)

    def gain(self, e_norm: float) -> float:
        p = self.p
        d = p.lambda_0 - p.lambda_inf
        if d <= 0.0:
            return p.lambda_0
        return d * math.exp(-p.lambda_slope * e_norm / d) + p.lambda_inf

    def step(self, obs: Observation) -> VelocitySetpoint | None:
        """The setpoint for one sample, or None (target not seen / not usable: the caller holds)."""
        if obs.bearings_frd is None or len(obs.bearings_frd) * 2 != self.s_star.size:
            return None
        pts = level_image_points(obs.bearings_frd, obs.q_wxyz)
        if pts is None:
            return None
        Z = self.p.depth_est_m
        L = np.empty((2 * len(pts), 4))
        for i, (x, y) in enumerate(pts):
            L[2 * i] = (-1.0 / Z, 0.0, x / Z, y)
            L[2 * i + 1] = (0.0, -1.0 / Z, y / Z, -x)
        e = np.asarray(pts, dtype=float).reshape(-1) - self.s_star
        v = -self.gain(float(np.linalg.norm(e))) * (np.linalg.pinv(L) @ e)
        yaw = quat_to_euler(obs.q_wxyz)[2]
        c, s = math.cos(yaw), math.sin(yaw)
        vn, ve = c * v[0] - s * v[1], s * v[0] + c * v[1]     # level frame -> NED
        return clamp_velocity(VelocitySetpoint(obs.t_s, (float(vn), float(ve), float(v[2])), float(v[3])),
                              self.p.envelope)
