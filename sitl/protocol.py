"""MAVLink numbers the emulated autopilots use, and the finiteness check of hostile input.

Values per the MAVLink common dialect (MAV_RESULT, MAV_PARAM_TYPE, MAV_SEVERITY,
SET_ATTITUDE_TARGET type_mask, MAV_LANDED_STATE); kept here so every module names them once.
"""

from __future__ import annotations

import math

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4

MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6

# type_mask bits of SET_ATTITUDE_TARGET
TM_ROLL_RATE_IGNORE, TM_PITCH_RATE_IGNORE, TM_YAW_RATE_IGNORE = 1, 2, 4
TM_THROTTLE_IGNORE, TM_ATTITUDE_IGNORE = 64, 128
TM_RATES = 7

LANDED_UNDEFINED, LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 0, 1, 2, 3, 4


def finite(*v: float) -> bool:
    """True when every value is a finite int or float (hostile fields are checked with this)."""
    return all(isinstance(a, (int, float)) and math.isfinite(a) for a in v)
