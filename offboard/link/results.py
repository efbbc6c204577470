"""The result of a link request: MAV_RESULT's own codes plus three of ours.

A `Pending` (base.py) resolves to one of these. The autopilot's answer keeps its MAV_RESULT
value (0..6); what the link decided itself is negative, so it can never be mistaken for an
autopilot's code: TIMEOUT (no answer within the request's host-time timeout), NO_VEHICLE
(nothing identified yet, nothing was sent), SUPERSEDED (a newer request of the same kind
replaced this one before it was answered).
"""

from __future__ import annotations

from enum import IntEnum


class Result(IntEnum):
    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6
    TIMEOUT = -1
    NO_VEHICLE = -2
    SUPERSEDED = -3

    @classmethod
    def from_mav(cls, code: int) -> "Result":
        """A COMMAND_ACK.result -> Result (an unknown code is FAILED: nothing may count it as OK)."""
        try:
            return cls(int(code)) if 0 <= int(code) <= 6 else cls.FAILED
        except (TypeError, ValueError):
            return cls.FAILED

    @property
    def ours(self) -> bool:
        """True for the link's own verdicts (no autopilot answer behind them)."""
        return self.value < 0
