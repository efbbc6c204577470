"""One object for the runtime to fly a baseline instead of the backstepping Controller.

`BaselineController(kind, ...)` has reset(obs), step(obs) -> setpoint or None, hold(obs) ->
setpoint: the runtime calls step on each fresh observation and sends what it returns with
`position_target_fields` (SET_POSITION_TARGET_LOCAL_NED); None means "nothing to follow"
(target not seen, pose failed): the runtime's own safety logic decides, and hold(obs) is the
setpoint to send meanwhile (IBVS: zero velocity; PBVS: the position where the hold began).
Goal set-up: `desired_points_for` (IBVS s*) and `pbvs_goal_for` (PBVS goal) for a metric goal
(pad model + desired camera position) or a taught one (bearings recorded at the goal).
Pure: the PnP solver is injected (offboard.vision.pnp.pad_pose in the product).
"""

from __future__ import annotations

from collections.abc import Sequence

from offboard.baselines.ibvs import IbvsParams, KinematicIbvs, level_points_from_ned
from offboard.baselines.pbvs import Pbvs, PbvsParams, PoseSolver, camera_in_pad
from offboard.baselines.setpoints import Envelope, PositionSetpoint, VelocitySetpoint
from offboard.control.features import desired_bearings_ned
from offboard.frames import mat_vec, quat_to_rot
from offboard.types import Observation, Quat, Vec3

KINDS = ("ibvs", "pbvs")


def frd_to_ned(bearings_frd: Sequence[Vec3], q: Quat) -> list[Vec3]:
    """Body-frame (FRD) bearings rotated into NED by the attitude q (w, x, y, z)."""
    R = quat_to_rot(q)
    return [mat_vec(R, b) for b in bearings_frd]


def desired_points_for(model_points_m: Sequence[Vec3], desired_pos_m: Vec3,
                       taught: tuple[Sequence[Vec3], Quat] | None = None, yaw_rad: float = 0.0) -> list[tuple[float, float]]:
    """IBVS s*: level-camera points of the pad from the desired position (metric) or of the
    bearings recorded at the goal with their attitude (taught). ValueError when the goal sees
    a point at or above the camera's horizon (a level-camera point needs it below)."""
    ned = frd_to_ned(*taught) if taught is not None else list(desired_bearings_ned(model_points_m, desired_pos_m))
    if not all(b[2] > 1e-3 for b in ned):
        raise ValueError("the goal sees the pad at or above the camera's horizon: no IBVS features there")
    return level_points_from_ned(ned, yaw_rad)


def pbvs_goal_for(model_points_m: Sequence[Vec3], desired_pos_m: Vec3, solver: PoseSolver,
                  taught_bearings_frd: Sequence[Vec3] | None = None) -> Vec3:
    """PBVS goal in the pad frame: the desired position (metric) or where PnP puts the camera
    from the bearings recorded at the goal (taught; falls back to metric when PnP fails)."""
    if taught_bearings_frd is not None:
        got = camera_in_pad(taught_bearings_frd, model_points_m, solver)
        if got is not None:
            return got[0]
    return tuple(desired_pos_m)  # type: ignore[return-value]


class BaselineController:
    """kind 'ibvs' (desired_points, ibvs params) or 'pbvs' (goal_m, model, solver)."""

    def __init__(self, kind: str, *, desired_points: Sequence[tuple[float, float]] | None = None,
                 ibvs: IbvsParams = IbvsParams(), goal_m: Vec3 | None = None,
                 model_points_m: Sequence[Vec3] | None = None, solver: PoseSolver | None = None,
                 pbvs: PbvsParams = PbvsParams()):
        if kind not in KINDS:
            raise ValueError(f"unknown baseline {kind!r}; choose one of {', '.join(KINDS)}")
        self.kind = kind
        if kind == "ibvs":
            if desired_points is None:
                raise ValueError("ibvs needs desired_points")
            self.law: KinematicIbvs | Pbvs = KinematicIbvs(desired_points, ibvs)
        else:
            if goal_m is None or model_points_m is None or solver is None:
                raise ValueError("pbvs needs goal_m, model_points_m and solver")
            self.law = Pbvs(goal_m, model_points_m, solver, pbvs)
        self._hold_pos: Vec3 | None = None

    @property
    def envelope(self) -> Envelope:
        """The limits every setpoint of this law must respect (the runtime clamps to them)."""
        return self.law.p.envelope

    def reset(self, obs: Observation | None = None) -> None:
        self._hold_pos = None

    def step(self, obs: Observation) -> VelocitySetpoint | PositionSetpoint | None:
        """Never raises: a failure inside is 'nothing to follow' (None)."""
        try:
            sp = self.law.step(obs)
        except Exception:  # noqa: BLE001 - per-tick code must not raise
            return None
        if sp is not None:
            self._hold_pos = None
        return sp

    def hold(self, obs: Observation | None) -> VelocitySetpoint | PositionSetpoint | None:
        t = obs.t_s if obs is not None else 0.0
        if self.kind == "ibvs":
            return VelocitySetpoint(t, (0.0, 0.0, 0.0), 0.0)
        if self._hold_pos is None and obs is not None and obs.pos_ned_m is not None:
            self._hold_pos = obs.pos_ned_m
        return None if self._hold_pos is None else PositionSetpoint(t, self._hold_pos, None)
