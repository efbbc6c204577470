"""ArduPilot's parameter codec (GCS_Param.cpp, AP_Param::set_float): the value travels as a
C-cast float whatever the type; param_type of a PARAM_SET is not checked; an integer parameter
takes the value rounded toward zero after adding 0.01 (away from zero), and a value outside the
type's range is not applied."""

from __future__ import annotations

import math

from sitl.params import Param, ParamCodec
from sitl.protocol import MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32

INT_RANGE = {MAV_PARAM_TYPE_INT8: (-128, 127), MAV_PARAM_TYPE_INT16: (-32768, 32767),
             MAV_PARAM_TYPE_INT32: (-2**31, 2**31 - 1)}


class ArduPilotParamCodec(ParamCodec):
    """The C-cast codec: integers rounded as AP_Param does, out-of-range values refused (None)."""

    def decode(self, p: Param, value: float, ptype: int) -> float | None:
        rng = INT_RANGE.get(p.ptype)
        if rng is None or not math.isfinite(value):
            return value
        if not (rng[0] <= value <= rng[1]):
            return None
        return float(int(value + (0.01 if value >= 0 else -0.01)))
