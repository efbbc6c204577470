"""The three laws behind one interface for the campaign's flight loop: goal set-up (taught or
metric), one step per observation -> the MAVLink setpoint message, and the hold each sends
when it has nothing to follow. Only the law differs between them; the loop, telemetry,
camera and autopilot are the same.

- backstepping: offboard.control.controller.Controller -> SET_ATTITUDE_TARGET (body rates +
  thrust, type_mask 128), as the product's link sends it.
- ibvs: offboard.baselines.ibvs.KinematicIbvs -> SET_POSITION_TARGET_LOCAL_NED velocity + yaw rate.
- pbvs: offboard.baselines.pbvs.Pbvs (offboard.vision.pnp.pad_pose) -> position setpoints.
Frames: NED, FRD; the pad model is the configured corners scaled by the scenario's marker size.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mav

from offboard.baselines.ibvs import IbvsParams, KinematicIbvs, level_points_from_ned
from offboard.baselines.pbvs import Pbvs, camera_in_pad
from offboard.baselines.setpoints import PositionSetpoint, VelocitySetpoint, position_target_fields
from offboard.config import Config
from offboard.control.controller import Controller
from offboard.control.features import desired_bearings_ned
from offboard.frames import euler_to_quat, quat_to_euler, quat_to_rot
from offboard.types import Observation, Vec3
from offboard.vision.pnp import pad_pose

TYPE_MASK_RATES = 128        # body rates + thrust, attitude ignored
TYPE_MASK_ATTITUDE = 7       # attitude + thrust, body rates ignored


def position_target_msg(t_ms: int, sp: VelocitySetpoint | PositionSetpoint) -> Any:
    f = position_target_fields(sp)
    return mav.MAVLink_set_position_target_local_ned_message(
        t_ms, 1, 1, f["coordinate_frame"], f["type_mask"], f["x"], f["y"], f["z"], f["vx"], f["vy"], f["vz"],
        f["afx"], f["afy"], f["afz"], f["yaw"], f["yaw_rate"])


def to_ned(bearings_frd, q_wxyz) -> list[Vec3]:
    R = quat_to_rot(q_wxyz)
    return [(R[0] * b[0] + R[1] * b[1] + R[2] * b[2], R[3] * b[0] + R[4] * b[1] + R[5] * b[2],
             R[6] * b[0] + R[7] * b[1] + R[8] * b[2]) for b in bearings_frd]


class Law:
    """name, reset(obs), step(obs) -> message or None (None: the loop sends hold(obs))."""

    name = "law"

    def reset(self, obs: Observation) -> None:
        pass

    def step(self, obs: Observation) -> Any:
        raise NotImplementedError

    def hold(self, obs: Observation | None, t_ms: int) -> Any:
        raise NotImplementedError


class BacksteppingLaw(Law):
    name = "backstepping"

    def __init__(self, cfg: Config, hover_norm: float, goal_bearings_ned: list[Vec3] | None):
        self.ctl = Controller(cfg, hover_thrust_norm=hover_norm)
        if goal_bearings_ned is not None:        # taught: s* from the bearings recorded at the goal
            w = self.ctl.weights
            self.ctl.sstar_ned = tuple(sum(a * b[i] for a, b in zip(w, goal_bearings_ned)) for i in range(3))

    def reset(self, obs: Observation) -> None:
        self.ctl.reset(obs)

    def _msg(self, cmd, t_ms: int) -> Any:
        r = cmd.rate_frd_rad_s
        return mav.MAVLink_set_attitude_target_message(t_ms, 1, 1, TYPE_MASK_RATES, [1.0, 0.0, 0.0, 0.0],
                                                       r[0], r[1], r[2], cmd.thrust_norm)

    def step(self, obs: Observation) -> Any:
        cmd, status = self.ctl.step(obs)
        if status.extra.get("fault"):
            return None
        return self._msg(cmd, int(obs.t_s * 1000))

    def hold(self, obs: Observation | None, t_ms: int) -> Any:
        """Level ATTITUDE (quaternion, rates ignored) at the last heading and the estimated
        hover thrust: the autopilot levels itself, so the hold needs no fresh telemetry
        (rate commands computed from a stale attitude would keep turning the vehicle)."""
        yaw = quat_to_euler(obs.q_wxyz)[2] if obs is not None else 0.0
        q = euler_to_quat(0.0, 0.0, yaw)
        th = min(max(self.ctl.estimator.hover_norm, 0.1), 0.9)
        return mav.MAVLink_set_attitude_target_message(t_ms, 1, 1, TYPE_MASK_ATTITUDE, list(q), 0.0, 0.0, 0.0, th)


class IbvsLaw(Law):
    name = "ibvs"

    def __init__(self, cfg: Config, model_points: list[Vec3], depth_est_m: float, goal_bearings_ned: list[Vec3] | None):
        if goal_bearings_ned is None:
            goal_bearings_ned = list(desired_bearings_ned(model_points, cfg.desired.position_m))
        self.law = KinematicIbvs(level_points_from_ned(goal_bearings_ned, 0.0), IbvsParams(depth_est_m=depth_est_m))

    def step(self, obs: Observation) -> Any:
        sp = self.law.step(obs)
        return None if sp is None else position_target_msg(int(obs.t_s * 1000), sp)

    def hold(self, obs: Observation | None, t_ms: int) -> Any:
        t = obs.t_s if obs is not None else t_ms / 1000.0
        return position_target_msg(t_ms, VelocitySetpoint(t, (0.0, 0.0, 0.0), 0.0))


class PbvsLaw(Law):
    name = "pbvs"

    def __init__(self, cfg: Config, model_points: list[Vec3], goal_bearings_frd=None):
        goal = tuple(cfg.desired.position_m)
        if goal_bearings_frd is not None:        # taught: where PnP puts the camera at the goal
            got = camera_in_pad(goal_bearings_frd, model_points, pad_pose)
            if got is not None:
                goal = got[0]
        self.law = Pbvs(goal, model_points, pad_pose)
        self._hold_pos: Vec3 | None = None

    def step(self, obs: Observation) -> Any:
        sp = self.law.step(obs)
        if sp is None:
            return None
        self._hold_pos = None
        return position_target_msg(int(obs.t_s * 1000), sp)

    def hold(self, obs: Observation | None, t_ms: int) -> Any:
        if self._hold_pos is None and obs is not None and obs.pos_ned_m is not None:
            self._hold_pos = obs.pos_ned_m       # stay where the hold began
        p = self._hold_pos or (0.0, 0.0, -2.0)
        return position_target_msg(t_ms, PositionSetpoint(t_ms / 1000.0, p, None))


def make_law(name: str, cfg: Config, hover_norm: float, model_points: list[Vec3], depth_factor: float,
             taught_bearings_frd: tuple[Vec3, ...] | None, taught_q: tuple) -> Law:
    """The law `name` for a scenario. taught_bearings_frd: bearings recorded at the goal (attitude
    taught_q), None for a metric goal."""
    taught_ned = to_ned(taught_bearings_frd, taught_q) if taught_bearings_frd is not None else None
    if name == "backstepping":
        g = cfg.gains
        c = cfg.replace(target={"points_m": [list(p) for p in model_points]},
                        gains={"depth_min_m": g.depth_min_m * depth_factor, "depth_max_m": g.depth_max_m * depth_factor})
        return BacksteppingLaw(c, hover_norm, taught_ned)
    if name == "ibvs":
        depth = 0.5 * (cfg.gains.depth_min_m + cfg.gains.depth_max_m) * depth_factor
        return IbvsLaw(cfg, model_points, depth, taught_ned)
    if name == "pbvs":
        return PbvsLaw(cfg, model_points, taught_bearings_frd)
    raise ValueError(f"unknown controller {name!r}; choose backstepping, ibvs or pbvs")
