"""PBVS: the pad's pose from solvePnP on its corners -> where the camera is relative to the pad
-> a position setpoint for the autopilot's own position controller.

Frames: camera = body FRD (optical axis body +z); the pad frame is the model's (the corners as
configured, NED-aligned offsets about the pad centre). solvePnP gives R_cm, t_cm (pad -> camera);
the camera in the pad frame is c_m = -R_cm^T t_cm. The error to the goal (goal_m: the camera
position wanted in the pad frame) is rotated into NED through the measured attitude
(e_ned = R_nb R_cm e_m, so the pad's heading need not be known) and added to the autopilot's
own position estimate: pos_sp = pos_est + e_ned. The estimate's drift cancels (the autopilot
flies to its estimate plus a visually measured offset). A wrong marker size scales t_cm and so
the metric goal; a taught goal (c_m recorded at the goal with the same model) is not affected.
The PnP solver is passed in (offboard.vision.pnp.pad_pose): this module does not import cv2.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from offboard.baselines.setpoints import Envelope, PositionSetpoint, clamp_position
from offboard.frames import mat_t_vec, mat_vec, quat_to_rot
from offboard.types import Mat3, Observation, Vec3

PoseSolver = Callable[[Sequence[tuple[float, float]], Sequence[Vec3]], "tuple[Mat3, Vec3] | None"]


@dataclass(frozen=True, slots=True)
class PbvsParams:
    envelope: Envelope = Envelope()


def camera_in_pad(bearings_frd: Sequence[Vec3], model_points_m: Sequence[Vec3],
                  solver: PoseSolver) -> tuple[Vec3, Mat3] | None:
    """(c_m, R_cm): the camera position in the pad frame (m) and the pad -> camera rotation."""
    pts = []
    for b in bearings_frd:
        if b[2] < 1e-3:
            return None
        pts.append((b[0] / b[2], b[1] / b[2]))
    pose = solver(pts, model_points_m)
    if pose is None:
        return None
    R, t = pose
    cx, cy, cz = mat_t_vec(R, t)
    return (-cx, -cy, -cz), R


class Pbvs:
    """goal_m: the camera position wanted in the pad frame (metric: the configured desired
    position; taught: camera_in_pad measured at the goal)."""

    def __init__(self, goal_m: Vec3, model_points_m: Sequence[Vec3], solver: PoseSolver,
                 params: PbvsParams = PbvsParams()):
        self.goal_m = tuple(float(c) for c in goal_m)
        self.model = [tuple(float(c) for c in p) for p in model_points_m]
        self.solver = solver
        self.p = params

    def step(self, obs: Observation) -> PositionSetpoint | None:
        """The setpoint for one sample; None when the target is not seen, the pose fails or the
        sample has no position estimate (the caller holds)."""
        if obs.bearings_frd is None or obs.pos_ned_m is None:
            return None
        got = camera_in_pad(obs.bearings_frd, self.model, self.solver)
        if got is None:
            return None
        c, Rcm = got
        e_m = (self.goal_m[0] - c[0], self.goal_m[1] - c[1], self.goal_m[2] - c[2])
        e_n = mat_vec(quat_to_rot(obs.q_wxyz), mat_vec(Rcm, e_m))   # pad -> camera/body (R_cm) -> NED (R_nb)
        p = obs.pos_ned_m
        return clamp_position(PositionSetpoint(obs.t_s, (p[0] + e_n[0], p[1] + e_n[1], p[2] + e_n[2])), p,
                              self.p.envelope)
