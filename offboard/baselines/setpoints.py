"""Velocity and position setpoints of the baselines, and their SET_POSITION_TARGET_LOCAL_NED
fields (the link sends them; this module only encodes).

Frames: NED local (the autopilot's EKF origin), m, m/s, rad. type_mask bits (MAVLink
POSITION_TARGET_TYPEMASK): 1/2/4 x/y/z ignored, 8/16/32 vx/vy/vz, 64/128/256 acceleration,
512 force, 1024 yaw, 2048 yaw rate. Masks here ignore whole groups, so PX4 (per axis) and
ArduPilot (all three or none) read them the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.types import Vec3

MAV_FRAME_LOCAL_NED = 1
TM_IGNORE_POS = 1 | 2 | 4
TM_IGNORE_VEL = 8 | 16 | 32
TM_IGNORE_ACC = 64 | 128 | 256
TM_IGNORE_YAW = 1024
TM_IGNORE_YAW_RATE = 2048
# velocity + yaw rate (position, acceleration, yaw ignored) = 1479
MASK_VELOCITY_YAW_RATE = TM_IGNORE_POS | TM_IGNORE_ACC | TM_IGNORE_YAW
# position + yaw (velocity, acceleration, yaw rate ignored) = 2552
MASK_POSITION_YAW = TM_IGNORE_VEL | TM_IGNORE_ACC | TM_IGNORE_YAW_RATE
# position only, heading held (yaw and yaw rate ignored) = 3576
MASK_POSITION = TM_IGNORE_VEL | TM_IGNORE_ACC | TM_IGNORE_YAW | TM_IGNORE_YAW_RATE


@dataclass(frozen=True, slots=True)
class VelocitySetpoint:
    """t_s: sample time it answers (vehicle clock, s); vel_ned_m_s: NED velocity; yaw_rate_rad_s."""

    t_s: float
    vel_ned_m_s: Vec3
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    """t_s: sample time it answers (s); pos_ned_m: NED position (local origin); yaw_rad: heading
    or None to hold the current one."""

    t_s: float
    pos_ned_m: Vec3
    yaw_rad: float | None = None


@dataclass(frozen=True, slots=True)
class Envelope:
    """What a setpoint may ask: speeds (m/s), yaw rate (rad/s), distance of a position
    setpoint from the vehicle's estimate (m)."""

    max_speed_xy_m_s: float = 2.0
    max_speed_z_m_s: float = 1.0
    max_yaw_rate_rad_s: float = 1.0
    max_step_m: float = 5.0


def _finite(*v: float) -> bool:
    return all(isinstance(a, (int, float)) and math.isfinite(a) for a in v)


def clamp_velocity(sp: VelocitySetpoint, env: Envelope = Envelope()) -> VelocitySetpoint | None:
    """The setpoint inside the envelope (direction kept), or None when not finite."""
    vn, ve, vd = sp.vel_ned_m_s
    if not _finite(vn, ve, vd, sp.yaw_rate_rad_s, sp.t_s):
        return None
    s = math.hypot(vn, ve)
    if s > env.max_speed_xy_m_s:
        vn, ve = vn * env.max_speed_xy_m_s / s, ve * env.max_speed_xy_m_s / s
    vd = max(-env.max_speed_z_m_s, min(env.max_speed_z_m_s, vd))
    r = max(-env.max_yaw_rate_rad_s, min(env.max_yaw_rate_rad_s, sp.yaw_rate_rad_s))
    return VelocitySetpoint(sp.t_s, (vn, ve, vd), r)


def clamp_position(sp: PositionSetpoint, pos_est_ned_m: Vec3, env: Envelope = Envelope()) -> PositionSetpoint | None:
    """The setpoint at most env.max_step_m from the estimate (on the same line), or None when
    not finite."""
    if not _finite(*sp.pos_ned_m, *pos_est_ned_m, sp.t_s) or (sp.yaw_rad is not None and not _finite(sp.yaw_rad)):
        return None
    d = [sp.pos_ned_m[i] - pos_est_ned_m[i] for i in range(3)]
    n = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    if n > env.max_step_m:
        d = [c * env.max_step_m / n for c in d]
    return PositionSetpoint(sp.t_s, (pos_est_ned_m[0] + d[0], pos_est_ned_m[1] + d[1], pos_est_ned_m[2] + d[2]),
                            sp.yaw_rad)


def position_target_fields(sp: VelocitySetpoint | PositionSetpoint) -> dict[str, float | int]:
    """SET_POSITION_TARGET_LOCAL_NED fields (besides time_boot_ms and the target ids) of a
    setpoint already inside its envelope: coordinate_frame, type_mask, x..afz, yaw, yaw_rate."""
    f: dict[str, float | int] = dict(coordinate_frame=MAV_FRAME_LOCAL_NED, x=0.0, y=0.0, z=0.0, vx=0.0,
                                     vy=0.0, vz=0.0, afx=0.0, afy=0.0, afz=0.0, yaw=0.0, yaw_rate=0.0)
    if isinstance(sp, VelocitySetpoint):
        f["type_mask"] = MASK_VELOCITY_YAW_RATE
        f["vx"], f["vy"], f["vz"] = (float(c) for c in sp.vel_ned_m_s)
        f["yaw_rate"] = float(sp.yaw_rate_rad_s)
    else:
        f["type_mask"] = MASK_POSITION if sp.yaw_rad is None else MASK_POSITION_YAW
        f["x"], f["y"], f["z"] = (float(c) for c in sp.pos_ned_m)
        if sp.yaw_rad is not None:
            f["yaw"] = float(sp.yaw_rad)
    return f


def finite_target_fields(sp: object) -> dict[str, float | int] | None:
    """position_target_fields(sp) when sp is a VelocitySetpoint / PositionSetpoint whose every
    field is finite; None otherwise (what a link refuses to send)."""
    if not isinstance(sp, (VelocitySetpoint, PositionSetpoint)):
        return None
    try:
        f = position_target_fields(sp)
    except (TypeError, ValueError):
        return None
    return f if all(isinstance(v, (int, float)) and math.isfinite(v) for v in f.values()) else None
