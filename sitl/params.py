"""Autopilot parameters and the MAVLink parameter protocol (PARAM_REQUEST_LIST / _READ / SET).

Each flavour gives its parameter table (name -> default value, MAV_PARAM_TYPE) and a codec: how
a value travels in PARAM_VALUE.param_value (PX4 sends integers bytewise, ArduPilot C-casts) and
which PARAM_SET it accepts. Hostile input never raises: it is counted in `ap.rejected`.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

SEV_ERROR = 3      # MAV_SEVERITY_ERROR: PX4_ERR's level


class Param:
    """One parameter: its name, current value (stored as float) and MAV_PARAM_TYPE."""

    __slots__ = ("name", "value", "ptype")

    def __init__(self, name: str, value: float, ptype: int):
        self.name, self.value, self.ptype = name, value, ptype


class ParamCodec:
    """Plain float on the wire both ways, any param_type accepted (the base rule; flavours
    override)."""

    def refusal(self, p: Param, ptype: int) -> str | None:
        """Why a PARAM_SET with this param_type is refused (None: it is not)."""
        return None

    def encode(self, p: Param) -> float:
        """The float that goes into PARAM_VALUE.param_value."""
        return p.value

    def decode(self, p: Param, value: float, ptype: int) -> float | None:
        """The value a PARAM_SET (param_value, param_type) sets, or None to refuse it."""
        return value


class ParamHost(Protocol):
    """What the parameter protocol needs from its autopilot."""

    outbox: list[Any]
    rejected: int

    def event(self, text: str, severity: int | None = None) -> None: ...

    def statustext(self, severity: int, text: str) -> None: ...


class ParamTable:
    """The ordered parameter set of one autopilot (index = position in the table)."""

    def __init__(self, flavour: str, defaults: dict[str, tuple[float, int]],
                 overrides: dict[str, float] | None, codec: ParamCodec):
        self.codec = codec
        self.params: dict[str, Param] = {n: Param(n, float(v), t) for n, (v, t) in defaults.items()}
        self.names = list(self.params)
        for k, val in (overrides or {}).items():
            if k not in self.params:
                raise ValueError(f"unknown {flavour} parameter {k!r}")
            self.params[k].value = float(val)

    def value(self, name: str) -> float:
        return self.params[name].value

    def value_msg(self, p: Param) -> Any:
        idx = self.names.index(p.name)
        return mavlink.MAVLink_param_value_message(p.name.encode(), self.codec.encode(p), p.ptype,
                                                   len(self.names), idx)

    def handle(self, host: ParamHost, msg: Any, mtype: str) -> None:
        """Answer PARAM_REQUEST_LIST / PARAM_REQUEST_READ, apply PARAM_SET (echoing PARAM_VALUE)."""
        if mtype == "PARAM_REQUEST_LIST":
            for name in self.names:
                host.outbox.append(self.value_msg(self.params[name]))
            return
        pid = msg.param_id
        if isinstance(pid, bytes):
            pid = pid.decode("ascii", "replace")
        pid = pid.rstrip("\x00")
        if mtype == "PARAM_REQUEST_READ":
            p = self.params.get(pid)
            if p is None and 0 <= msg.param_index < len(self.names):
                p = self.params[self.names[msg.param_index]]
            if p is not None:
                host.outbox.append(self.value_msg(p))
            return
        # PARAM_SET
        p = self.params.get(pid)
        if p is None:
            host.rejected += 1
            return
        why = self.codec.refusal(p, msg.param_type)
        if why is not None:
            host.rejected += 1
            host.event(why)
            host.statustext(SEV_ERROR, why)
            return
        val = self.codec.decode(p, msg.param_value, msg.param_type)
        if val is None or not math.isfinite(val):
            host.rejected += 1
            return
        p.value = val
        host.event(f"param {pid} = {val:g}")
        host.outbox.append(self.value_msg(p))
