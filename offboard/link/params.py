"""Parameters on the wire: the type the autopilot reported, PX4's bytewise integer encoding,
PARAM_SET with a read-back check, and prepare_offboard's per-parameter state (pure; the link
sends what it is told to).

Encoding (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_*): PX4 puts an integer parameter's bytes in
the float field (BYTEWISE: INT32 1 travels as the float whose bits are 0x00000001); ArduPilot
casts the integer to float (C_CAST). PX4 ignores a PARAM_SET whose type is not the parameter's
own ("param types mismatch"), so a set uses the type the autopilot reported in PARAM_VALUE and
the parameter is read before it is written. A set is applied when PARAM_VALUE echoes the value
with that type.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field

from offboard.dialect import PARAM_TYPE_REAL32, Dialect, ParamCheck
from offboard.link.base import Pending
from offboard.link.results import Result

# MAV_PARAM_TYPE -> struct format of its bytes (little endian) in the 4-byte float field
INT_FORMATS = {1: "<B", 2: "<b", 3: "<H", 4: "<h", 5: "<I", 6: "<i"}
TYPE_NAMES = {1: "UINT8", 2: "INT8", 3: "UINT16", 4: "INT16", 5: "UINT32", 6: "INT32", 7: "UINT64",
              8: "INT64", 9: "REAL32", 10: "REAL64"}


def encode_value(value: float, ptype: int, bytewise: bool) -> float:
    """The float to put in PARAM_SET.param_value for a parameter of type ptype."""
    fmt = INT_FORMATS.get(ptype)
    if fmt is None:
        return float(value)
    iv = int(round(value))
    if not bytewise:
        return float(iv)
    raw = struct.pack(fmt, iv).ljust(4, b"\x00")
    return struct.unpack("<f", raw)[0]


def decode_value(raw_value: float, ptype: int, bytewise: bool, raw_bytes: bytes | None = None) -> float:
    """PARAM_VALUE.param_value -> the parameter's value (raw_bytes: the field's 4 bytes as sent,
    when known: a NaN-patterned integer survives only that way)."""
    fmt = INT_FORMATS.get(ptype)
    if fmt is None or not bytewise:
        return float(raw_value)
    try:
        b = raw_bytes if raw_bytes is not None and len(raw_bytes) >= 4 else struct.pack("<f", raw_value)
        return float(struct.unpack(fmt, b[:struct.calcsize(fmt)])[0])
    except (struct.error, OverflowError, ValueError):
        return math.nan


def same_value(a: float, b: float) -> bool:
    """Equal as a float32 parameter stores them."""
    return math.isfinite(a) and math.isfinite(b) and abs(a - b) <= 1e-5 * max(1.0, abs(a))


@dataclass
class ParamSet:
    """One PARAM_SET in flight: resolved ACCEPTED by an echo with this value and type, FAILED by
    an echo that differs (the autopilot kept its old value, or reports another type)."""

    pend: Pending
    name: str
    value: float
    ptype: int

    def on_echo(self, value: float, ptype: int) -> None:
        if self.pend.done:
            return
        if ptype != self.ptype:
            self.pend.resolve(Result.FAILED, f"{self.name} is {TYPE_NAMES.get(ptype, ptype)}, "
                                             f"sent as {TYPE_NAMES.get(self.ptype, self.ptype)}")
        elif same_value(value, self.value):
            self.pend.resolve(Result.ACCEPTED)
        else:
            self.pend.resolve(Result.FAILED, f"{self.name} read back {value:g}, not {self.value:g}")


class ParamStore:
    """Values and types as the autopilot reported them (decoded with its dialect)."""

    def __init__(self):
        self.values: dict[str, float] = {}
        self.types: dict[str, int] = {}
        self.rejected = 0   # non-finite PARAM_VALUEs not stored

    def on_value(self, name: str, raw_value: float, ptype: int, dialect: Dialect | None,
                 raw_bytes: bytes | None = None) -> float:
        """Store a PARAM_VALUE; returns the decoded value. A non-finite one (no autopilot stores
        NaN or inf in a parameter: garbage on the wire) is returned but not stored, so the
        parameter stays unknown and is read again, and no check ever sees it."""
        v = decode_value(raw_value, ptype, bool(dialect and dialect.param_bytewise), raw_bytes)
        if not math.isfinite(v):
            self.rejected += 1
            return v
        self.values[name] = v
        self.types[name] = int(ptype)
        return v

    def type_of(self, name: str, dialect: Dialect | None) -> int:
        """The reported type, else what the dialect says it stores the name as."""
        t = self.types.get(name)
        if t is not None:
            return t
        return dialect.param_type(name) if dialect is not None else PARAM_TYPE_REAL32


@dataclass
class PrepareOffboard:
    """prepare_offboard's state: each check's parameter is read, set (with its reported type)
    if not right, and read back; ACCEPTED once all are right, FAILED naming the parameter once
    `max_attempts` sets of it did not apply. Driven by `step` (the link's service/poll)."""

    pend: Pending
    checks: tuple[ParamCheck, ...]
    max_attempts: int = 3
    good: dict[str, float] = field(default_factory=dict)
    attempts: dict[str, int] = field(default_factory=dict)
    sets: dict[str, ParamSet] = field(default_factory=dict)
    reasons: dict[str, str] = field(default_factory=dict)

    def names(self) -> list[str]:
        return [c.name for c in self.checks]

    def step(self, name: str, params: ParamStore, now_s: float, request: Callable[[str], None],
             write: Callable[[str, float], ParamSet], changed: dict[str, float]) -> None:
        """Advance one parameter: read it, accept it, or (re)write it. `changed` records the
        value before our first write (restored at the end)."""
        pend = self.pend
        check = next((c for c in self.checks if c.name == name), None)
        if pend.done or check is None:
            return
        v = params.values.get(name)
        s = self.sets.get(name)
        if s is not None and s.pend.done and not s.pend.ok:
            self.reasons[name] = s.pend.message or s.pend.describe()
        if v is None:
            request(name)
        elif check.is_ok(v) and (s is None or s.pend.ok or same_value(v, s.value)):
            self.good[name] = v
        elif s is None or s.pend.done:
            n = self.attempts.get(name, 0)
            if n >= self.max_attempts:
                why = self.reasons.get(name, "no PARAM_VALUE echo")
                pend.resolve(Result.FAILED, f"{name} not applied after {n} attempts: {why}")
                return
            changed.setdefault(name, v)
            self.attempts[name] = n + 1
            self.sets[name] = write(name, check.fixed(v))
        if len(self.good) == len(self.checks):
            pend.resolve(Result.ACCEPTED, ", ".join(f"{k}={x:g}" for k, x in self.good.items()))

    def expire(self, now_s: float) -> None:
        if not self.pend.done and now_s - self.pend.sent_s > self.pend.timeout_s:
            missing = [n for n in self.names() if n not in self.good]
            why = "; ".join(f"{n}: {self.reasons[n]}" for n in missing if n in self.reasons)
            # a safety parameter not confirmed in time was not applied: FAILED, not a mere TIMEOUT
            self.pend.resolve(Result.FAILED, "not applied: " + ", ".join(missing) + (f" ({why})" if why else ""))
