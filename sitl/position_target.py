"""SET_POSITION_TARGET_LOCAL_NED as the emulated autopilots read it: frame, type_mask, fields.

The result is a `PositionTarget` in local NED (the EKF origin), per axis a position (m) and a
velocity feed-forward (m/s), each None when not commanded, plus the heading or heading rate.
Flavour rules (class attributes of the autopilot, no branching on its name):
- per_axis_mask True (PX4, mavlink_receiver -> trajectory_setpoint): each axis' position /
  velocity is used unless its own ignore bit is set.
- per_axis_mask False (ArduPilot, GCS_Mavlink handle_set_position_target_local_ned): position
  is ignored only when all three position bits are set (otherwise all three are used), the same
  for velocity.
- frames: the MAV_FRAME values accepted; LOCAL_OFFSET_NED / BODY_OFFSET_NED positions are
  relative to the current position, BODY_* vectors are rotated by the current heading.
- body_positions False (PX4 mavlink_receiver): in MAV_FRAME_BODY_NED only velocity is used
  (positions NaN), other frames are "unsupported".
Acceleration / force fields are not modelled: a target with neither a position nor a velocity
is rejected. Used fields must be finite. Frames: NED world; m, m/s, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

TM_POS = (1, 2, 4)
TM_VEL = (8, 16, 32)
TM_YAW_IGNORE = 1024
TM_YAW_RATE_IGNORE = 2048
FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9

Opt3 = tuple[float | None, float | None, float | None]


@dataclass(frozen=True, slots=True)
class PositionTarget:
    """One accepted setpoint: NED position (m) and velocity (m/s) per axis, None = not
    commanded; yaw_rad (heading) / yaw_rate_rad_s, None = not commanded."""

    pos_ned_m: Opt3
    vel_ned_m_s: Opt3
    yaw_rad: float | None
    yaw_rate_rad_s: float | None

    @property
    def velocity_only(self) -> bool:
        return all(p is None for p in self.pos_ned_m)


def parse_target(msg: Any, per_axis_mask: bool, frames: frozenset[int],
                 pos_now_ned_m: tuple[float, float, float], yaw_now_rad: float,
                 body_positions: bool = True) -> PositionTarget | None:
    """The PositionTarget a SET_POSITION_TARGET_LOCAL_NED asks for, or None (rejected)."""
    m = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    if frame not in frames:
        return None
    p_raw, v_raw = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
    if per_axis_mask:
        use_p = [not (m & b) for b in TM_POS]
        use_v = [not (m & b) for b in TM_VEL]
    else:
        up, uv = (m & 7) != 7, (m & 56) != 56
        use_p, use_v = [up] * 3, [uv] * 3
    if frame == FRAME_BODY_NED and not body_positions:
        use_p = [False, False, False]
    if not any(use_p) and not any(use_v):
        return None
    for use, val in zip(use_p + use_v, p_raw + v_raw):
        if use and not (isinstance(val, (int, float)) and math.isfinite(val)):
            return None
    body = frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)
    c, s = math.cos(yaw_now_rad), math.sin(yaw_now_rad)

    def rot(v: tuple[float, float, float]) -> tuple[float, float, float]:
        return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]) if body else v

    pz = rot(tuple(float(a) if u else 0.0 for a, u in zip(p_raw, use_p)))  # type: ignore[arg-type]
    if frame in (FRAME_LOCAL_OFFSET_NED, FRAME_BODY_OFFSET_NED):
        pz = (pz[0] + pos_now_ned_m[0], pz[1] + pos_now_ned_m[1], pz[2] + pos_now_ned_m[2])
    vz = rot(tuple(float(a) if u else 0.0 for a, u in zip(v_raw, use_v)))  # type: ignore[arg-type]
    pos: Opt3 = tuple(pz[i] if use_p[i] else None for i in range(3))  # type: ignore[assignment]
    vel: Opt3 = tuple(vz[i] if use_v[i] else None for i in range(3))  # type: ignore[assignment]
    yaw = None if m & TM_YAW_IGNORE or not math.isfinite(msg.yaw) else float(msg.yaw)
    yaw_rate = None if m & TM_YAW_RATE_IGNORE or not math.isfinite(msg.yaw_rate) else float(msg.yaw_rate)
    return PositionTarget(pos, vel, yaw, yaw_rate)
