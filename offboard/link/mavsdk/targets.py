"""A baseline's position / velocity target through MAVSDK: SET_POSITION_TARGET_LOCAL_NED sent
as is over MavlinkDirect (the raw MAVLink path), not through the Offboard plugin.

Why not Offboard: its setters do not carry what the laws ask. set_velocity_ned takes a yaw
ANGLE (IBVS commands a yaw RATE), set_velocity_body's yawspeed comes with a body-frame
velocity (rotated by a heading the autopilot reads later than we did), and set_position_ned
always commands a yaw (PBVS holds the current heading: yaw ignored). Offboard also re-sends
its last setpoint at 20 Hz on its own, which the raw message does not: what we stop sending
stops. The fields are offboard.baselines.setpoints.position_target_fields(sp), the same bytes
the pymavlink link packs (MAV_FRAME_LOCAL_NED, type_mask 1479 / 3576 / 2552).
"""

from __future__ import annotations

import json
from typing import Any

from offboard.baselines.setpoints import finite_target_fields
from offboard.link.base import VehicleInfo

MSG_NAME = "SET_POSITION_TARGET_LOCAL_NED"


def position_target_message(classes: dict[str, Any], info: VehicleInfo | None, sp: object,
                            time_boot_ms: int) -> Any | None:
    """The MavlinkMessage for sp to the identified vehicle (1/1 before), or None when sp is not
    a finite setpoint (nothing may be sent)."""
    f = finite_target_fields(sp)
    if f is None:
        return None
    ts, tc = (info.system_id, info.component_id) if info else (1, 1)
    fields = {"time_boot_ms": int(time_boot_ms) & 0xFFFFFFFF, "target_system": ts, "target_component": tc, **f}
    return classes["MavlinkMessage"](MSG_NAME, 0, 0, ts, tc, json.dumps(fields))
