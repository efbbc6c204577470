"""The VehicleLink protocol: observations in, setpoints out, modes and arming.

Every implementation is non-blocking and clock-agnostic: the caller passes `now_s` (wall time
or the lockstep sim clock) and drives `poll()` / `service()` from its own loop, so one runtime
state machine runs unchanged over an in-memory lockstep transport, UDP, TCP, serial or MAVSDK.
Commands that need an answer (mode, arm, takeoff, parameter set) return a `Pending` handle the
caller checks on later ticks; nothing here waits.

Mode names are generic (`GENERIC_MODES`); each link maps them to its autopilot's own mode
(PX4 OFFBOARD / AUTO.LOITER, ArduPilot GUIDED_NOGPS / LOITER, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from offboard.types import Command, Observation

# generic mode -> what it means
GENERIC_MODES = {
    "offboard": "external rate setpoints are flown (PX4 OFFBOARD, ArduPilot GUIDED_NOGPS)",
    "hold": "the autopilot holds position on its own (PX4 AUTO.LOITER, ArduPilot LOITER)",
    "takeoff": "the mode the autopilot's own takeoff is commanded from (PX4 AUTO.LOITER, ArduPilot GUIDED)",
    "land": "the autopilot lands (PX4 AUTO.LAND, ArduPilot LAND)",
    "rtl": "return to launch (PX4 AUTO.RTL, ArduPilot RTL)",
}

# MAV_RESULT
RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3
RESULT_FAILED = 4
RESULT_IN_PROGRESS = 5
RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED",
                4: "FAILED", 5: "IN_PROGRESS", 6: "CANCELLED", -1: "TIMEOUT"}
RESULT_TIMEOUT = -1  # no answer within the handle's timeout (ours, not MAV_RESULT)


@dataclass(frozen=True, slots=True)
class VehicleInfo:
    """Who answered: autopilot flavour ("px4" | "ardupilot"), MAVLink ids, MAV_TYPE."""

    autopilot: str
    system_id: int
    component_id: int
    mav_type: int


@dataclass(slots=True)
class Pending:
    """An outstanding request. `result` is a MAV_RESULT (or RESULT_TIMEOUT) once answered."""

    what: str
    sent_s: float
    timeout_s: float = 1.5
    result: int | None = None
    message: str = ""

    @property
    def done(self) -> bool:
        return self.result is not None

    @property
    def ok(self) -> bool:
        return self.result == RESULT_ACCEPTED

    def describe(self) -> str:
        r = "pending" if self.result is None else RESULT_NAMES.get(self.result, str(self.result))
        return f"{self.what}: {r}" + (f" ({self.message})" if self.message else "")


@dataclass(slots=True)
class LinkStats:
    """Counters a link keeps (never reset while the link lives)."""

    rx_messages: int = 0
    rx_bad: int = 0               # bytes that did not parse (bad CRC, bad prefix, unknown id)
    samples: int = 0              # observations produced
    samples_dropped: int = 0      # telemetry with non-finite / out-of-range fields, dropped
    setpoints_sent: int = 0
    setpoints_refused: int = 0    # non-finite or out-of-envelope commands that were NOT sent
    by_type: dict[str, int] = field(default_factory=dict)


@runtime_checkable
class VehicleLink(Protocol):
    """What the runtime needs from a vehicle. All methods are non-blocking and never raise
    on the per-tick path (poll, service, send_setpoint); connection problems show up as
    `last_rx_s` going stale."""

    info: VehicleInfo | None      # set once the autopilot's HEARTBEAT was seen
    stats: LinkStats

    def poll(self, now_s: float) -> list[Observation]:
        """Read everything that arrived; return the new, finite observations (oldest first)."""

    def service(self, now_s: float) -> None:
        """Periodic duties: our HEARTBEAT (1 Hz), request timeouts, rate checks."""

    def send_setpoint(self, cmd: Command, now_s: float) -> bool:
        """Body rates (rad/s FRD) + normalised thrust, as this autopilot reads them. Returns
        False (and sends nothing) for a non-finite command."""

    def set_mode(self, generic: str, now_s: float) -> Pending: ...
    def arm(self, arm: bool, now_s: float) -> Pending: ...
    def takeoff(self, alt_m: float, now_s: float) -> Pending: ...
    def request_telemetry(self, rate_hz: float, now_s: float) -> None: ...
    def prepare_offboard(self, now_s: float) -> Pending:
        """Whatever the autopilot needs before rate setpoints mean body rate + thrust
        (ArduPilot: GUID_OPTIONS bit 3). ACCEPTED when ready."""

    def restore_params(self, now_s: float) -> list[str]:
        """Set back every parameter prepare_offboard changed (the offboard-loss timeout,
        ArduPilot GUID_OPTIONS) to the value read before; returns their names. Never raises."""

    def mode_is(self, generic: str) -> bool: ...

    @property
    def mode_name(self) -> str | None: ...
    @property
    def armed(self) -> bool: ...
    @property
    def last_rx_s(self) -> float | None: ...
    @property
    def last_heartbeat_s(self) -> float | None: ...
    @property
    def hover_thrust_norm(self) -> float | None: ...
    @property
    def pos_ned_m(self) -> tuple[float, float, float] | None: ...

    def close(self) -> None: ...
