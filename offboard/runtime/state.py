"""Typed values of the mission: its states, its outcome, what it records, its parameters.

Times: every event carries `t_host_s` (the runner's one clock: sim time in lockstep,
time.monotonic() in real time, the clock timeouts are measured on) and `t_s` (vehicle time of
the newest sample when it happened, the autopilot's boot clock; None before the first sample).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from offboard.types import Command, ControllerStatus


class State(StrEnum):
    """connect -> telemetry -> ready -> [takeoff] -> acquire -> prestream -> engage -> servo
    -> [land] -> handback | done. A StrEnum, so `state == "servo"` and JSON keep the plain names."""

    CONNECT = "connect"
    TELEMETRY = "telemetry"
    READY = "ready"
    TAKEOFF = "takeoff"
    ACQUIRE = "acquire"
    PRESTREAM = "prestream"
    ENGAGE = "engage"
    SERVO = "servo"
    LAND = "land"
    HANDBACK = "handback"
    DONE = "done"


REPEAT_MAX_S = 0.05  # servo: longest a setpoint is repeated while no sample comes (s)
STREAMING_STATES = frozenset({State.PRESTREAM, State.ENGAGE, State.SERVO, State.LAND, State.HANDBACK})


@dataclass(frozen=True, eq=False)
class Outcome:
    """How the mission ended. kind: 'done' | 'hold' | 'aborted'; reason: e.g. 'target-lost',
    'link-lost' ('' for done). str() is the 'hold:<reason>' form the JSON carries,
    and an Outcome compares equal to that string."""

    kind: str
    reason: str = ""

    def __post_init__(self):
        if self.kind not in ("done", "hold", "aborted"):
            raise ValueError(f"outcome kind {self.kind!r}")

    def __str__(self) -> str:
        return self.kind if not self.reason else f"{self.kind}:{self.reason}"

    def __repr__(self) -> str:
        return f"Outcome({str(self)!r})"

    def __eq__(self, other) -> bool:
        if isinstance(other, Outcome):
            return (self.kind, self.reason) == (other.kind, other.reason)
        if isinstance(other, str):
            return str(self) == other
        return NotImplemented

    def __hash__(self) -> int:
        return hash(str(self))

    @classmethod
    def parse(cls, text: str) -> "Outcome":
        kind, _, reason = str(text).partition(":")
        return cls(kind, reason)


@dataclass(slots=True)
class Failsafe:
    """A safety rule fired. t_servo_s: s since servo engagement (None before it); t_host_s:
    the runner's clock; t_vehicle_s: vehicle time when it happened (None before any sample).
    `time_s` (alias `t_s`): the JSON failsafe's time_s, t_servo_s once engaged, else the host clock."""

    t_servo_s: float | None
    kind: str
    action: str
    message: str
    t_host_s: float = 0.0
    t_vehicle_s: float | None = None

    @property
    def time_s(self) -> float:
        return self.t_servo_s if self.t_servo_s is not None else self.t_host_s

    t_s = time_s


@dataclass(slots=True)
class Transition:
    """A state change. t_host_s: the runner's clock; t_vehicle_s: vehicle time (None before a
    sample). `t_s`: the host clock (t_host_s)."""

    t_host_s: float
    src: str
    dst: str
    reason: str
    t_vehicle_s: float | None = None

    @property
    def t_s(self) -> float:
        return self.t_host_s


@dataclass(slots=True)
class Tick:
    """What one step did: the setpoint sent (None: nothing on the wire) and controller status."""

    command: Command | None = None
    status: ControllerStatus | None = None


@dataclass(frozen=True)
class MissionParams:
    """Timing of the mission (s, on the runner's host clock) and what to do.

    takeoff_alt_m: None = the vehicle is already flying (fly without --takeoff).
    servo_duration_s: how long to servo before handing back (None: until stop()).
    handback: generic mode to hand the vehicle to at the end ('hold' or 'land'); 'hold' follows
      the autopilot's dialect (ArduPilot BRAKE then GUIDED, PX4 AUTO.LOITER).
    ready_timeout_s: how long the `ready` phase waits for heartbeat, position estimate and
      pre-arm checks (a real ArduPilot EKF needs ~40 s after boot).
    handback: generic mode to hand the vehicle to at the end: 'hold' (the dialect's choice,
      offboard.runtime.hold.handback_plan) or a mode that holds alone ('brake', 'guided', ...).
    handback_watch_s: after the hand-back, watch this long whether the vehicle holds: a descent
      beyond hold_descent_limit_m or a horizontal move beyond hold_move_limit_m (m, on the
      autopilot's estimate) is a failed hold, and the next holding mode is asked for.
    reacquire_max: after a target-lost failsafe, level-hover in offboard and re-engage the
      servo (a new engagement: controller reset) when the target is seen again
      (acquire_samples in a row) within reacquire_window_s, at most this many times; 0: a
      target loss hands back at once (hold:target-lost).
    reacquire_window_s: how long the level hold waits for the target (s, host clock).
    teach_s: teach by showing instead of servoing: once the target is in view after the
      takeoff, record teach_s seconds of observations with bearings (`Mission.taught`), then
      finish 'done:taught' without ever switching to offboard (None: servo).
    land: once the servo has settled on its own estimate, descend onto the target, touch down
      and disarm (offboard/runtime/landing.py, config section [land]); outcome done:landed.
    """

    takeoff_alt_m: float | None = 3.0
    servo_duration_s: float | None = 30.0
    handback: str = "hold"
    connect_timeout_s: float = 5.0
    telemetry_timeout_s: float = 10.0
    ready_timeout_s: float = 90.0
    takeoff_timeout_s: float = 60.0
    acquire_timeout_s: float = 15.0
    acquire_samples: int = 5
    prestream_s: float = 1.2            # PX4 wants ~1 s of stream before OFFBOARD is allowed
    engage_timeout_s: float = 5.0
    handback_timeout_s: float = 5.0
    handback_watch_s: float = 3.0
    hold_descent_limit_m: float = 0.3
    hold_move_limit_m: float = 1.0
    link_timeout_s: float | None = None  # None: the config's safety.link_timeout_s
    retry_s: float = 0.5                # re-send an unanswered / refused mode or arm request
    min_telemetry_hz: float = 20.0
    reacquire_max: int = 0
    reacquire_window_s: float = 3.0
    teach_s: float | None = None
    land: bool = False
