"""A second, foreign system on the vehicle's link, so a client can show it ignores it.

(sysid, compid 1): a second autopilot of the same flavour: HEARTBEAT at 1 Hz (same autopilot
type, armed, in the flavour's boot mode) plus decoy LOCAL_POSITION_NED and ATTITUDE at 10 Hz far
from the real vehicle (100 m north, 50 m up, rolled 0.5 rad), so telemetry taken from it shows.
Any other compid: a ground station (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID) HEARTBEAT at 1 Hz.
Encoded with its own source ids; unsigned (a foreign system does not hold our key).
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

DECOY_POS_NED_M = (100.0, 0.0, -50.0)
DECOY_ROLL_RAD = 0.5


class ForeignSystem:
    def __init__(self, ids: tuple[int, int], ap: Any, telemetry: Any):
        self.sysid, self.compid = ids
        self.autopilot = self.compid == 1
        self._ap = ap
        self._mav = mavlink.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        self.rates_us = {"FOREIGN_HEARTBEAT": 1_000_000}
        if self.autopilot:
            self.rates_us.update({"FOREIGN_LOCAL_POSITION_NED": 100_000, "FOREIGN_ATTITUDE": 100_000})

    def pack(self, name: str, t_us: int) -> bytes:
        """Bytes of the foreign system's stream `name` at t_us (us since our boot)."""
        ms = (t_us // 1000) & 0xFFFFFFFF
        if name == "FOREIGN_HEARTBEAT":
            if self.autopilot:
                ap = self._ap
                msg = mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_QUADROTOR, ap.MAV_AUTOPILOT,
                    mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                    0, mavlink.MAV_STATE_ACTIVE, 3)
            else:
                msg = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                        0, 0, mavlink.MAV_STATE_ACTIVE, 3)
        elif name == "FOREIGN_LOCAL_POSITION_NED":
            n, e, d = DECOY_POS_NED_M
            msg = mavlink.MAVLink_local_position_ned_message(ms, n, e, d, 0.0, 0.0, 0.0)
        else:
            msg = mavlink.MAVLink_attitude_message(ms, DECOY_ROLL_RAD, 0.0, 0.0, 0.0, 0.0, 0.0)
        return msg.pack(self._mav)
