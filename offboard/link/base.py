"""The VehicleLink protocol: observations in, setpoints out, modes and arming.

Every implementation is non-blocking and clock-agnostic: the caller passes `now_s` (wall time
or the lockstep sim clock) and drives `poll()` / `service()` from its own loop, so one runtime
state machine runs unchanged over an in-memory lockstep transport, UDP, TCP, serial or MAVSDK.
Commands that need an answer (mode, arm, takeoff, parameter set) return a `Pending` handle the
caller checks on later ticks; nothing here waits.

Mode names are generic (their meanings: offboard/dialect.py); each link maps them to its
autopilot's own mode (PX4 OFFBOARD / AUTO.LOITER, ArduPilot GUIDED_NOGPS / LOITER, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from offboard.link.results import Result
from offboard.types import Command, Observation, TruthSample

if TYPE_CHECKING:
    from offboard.baselines.setpoints import PositionSetpoint, VelocitySetpoint
    from offboard.dialect import Dialect


@dataclass(frozen=True, slots=True)
class VehicleInfo:
    """Who answered: autopilot flavour ("px4" | "ardupilot"), MAVLink ids, MAV_TYPE."""

    autopilot: str
    system_id: int
    component_id: int
    mav_type: int


@dataclass(slots=True)
class Pending:
    """An outstanding request. `result` is a `Result` once answered (the autopilot's
    MAV_RESULT, or the link's own TIMEOUT / NO_VEHICLE / SUPERSEDED). sent_s and timeout_s are
    on the driving clock (host time)."""

    what: str
    sent_s: float
    timeout_s: float = 1.5
    result: Result | None = None
    message: str = ""

    @property
    def done(self) -> bool:
        return self.result is not None

    @property
    def ok(self) -> bool:
        return self.result == Result.ACCEPTED

    def resolve(self, result: int, message: str = "") -> None:
        """Set the answer once (later answers to a done request are ignored)."""
        if self.result is None:
            self.result = result if isinstance(result, Result) else Result.from_mav(result)
            if message:
                self.message = message

    def expire(self, now_s: float, message: str) -> bool:
        """TIMEOUT if unanswered past timeout_s (host time); True when it just expired."""
        if self.result is None and now_s - self.sent_s > self.timeout_s:
            self.result, self.message = Result.TIMEOUT, message
            return True
        return False

    def describe(self) -> str:
        r = "pending" if self.result is None else self.result.name
        return f"{self.what}: {r}" + (f" ({self.message})" if self.message else "")


def refused(what: str, now_s: float, result: Result, message: str) -> Pending:
    """A request answered at once by the link itself (nothing was sent)."""
    return Pending(what, now_s, 0.0, result, message)


@dataclass(frozen=True, slots=True)
class EstimatorStatus:
    """The autopilot's own word on its estimate: PX4's ESTIMATOR_STATUS (flags, test ratios) or
    ArduPilot's EKF_STATUS_REPORT (the same ESTIMATOR_STATUS_FLAGS bits 0-9, variances as
    normalised test ratios); a ratio below 1 is an innovation inside its gate (NaN: not
    reported). t_host_s: when it arrived (driving clock)."""

    t_host_s: float
    source: str
    flags: int
    vel_ratio: float
    pos_horiz_ratio: float
    mag_ratio: float


@dataclass(frozen=True, slots=True)
class SensorHealth:
    """SYS_STATUS onboard_control_sensors_* bitmasks (MAV_SYS_STATUS_SENSOR)."""

    present: int
    enabled: int
    health: int


# the messages that carry the autopilot's position or velocity estimate (LinkStats.position_messages)
POSITION_MESSAGES = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ODOMETRY")


@dataclass(slots=True)
class LinkStats:
    """Counters a link keeps (never reset while the link lives)."""

    rx_messages: int = 0
    rx_bad: int = 0               # bytes that did not parse (bad CRC, bad prefix, unknown id)
    samples: int = 0              # observations produced
    samples_dropped: int = 0      # telemetry with non-finite / out-of-range fields, dropped
    setpoints_sent: int = 0
    setpoints_refused: int = 0    # non-finite or out-of-envelope commands that were NOT sent
    foreign: int = 0              # messages from another system than the identified autopilot
    unsigned: int = 0             # packets refused because signing is required and they were not
    truth_samples: int = 0        # ground-truth samples decoded (SITL only)
    imu_samples: int = 0          # specific-force samples decoded
    by_type: dict[str, int] = field(default_factory=dict)

    @property
    def position_messages(self) -> int:
        """Position or velocity estimates received (LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
        ODOMETRY), requested or not: from the count by type."""
        return sum(self.by_type.get(n, 0) for n in POSITION_MESSAGES)


@runtime_checkable
class VehicleLink(Protocol):
    """What the runtime needs from a vehicle. All methods are non-blocking and never raise
    on the per-tick path (poll, service, send_setpoint); connection problems show up as
    `last_rx_s` going stale."""

    info: VehicleInfo | None      # set once the autopilot's HEARTBEAT was seen
    dialect: "Dialect | None"     # set with info: the identified autopilot's wire conventions
    rc_present: bool              # RC_CHANNELS seen with rssi / chancount > 0 (False by default)
    truth: TruthSample | None     # newest simulator ground truth, local NED (SITL only)
    warnings: list[str]           # things said once (another system on the wire, ...)
    stats: LinkStats

    def poll(self, now_s: float) -> list[Observation]:
        """Read everything that arrived; return the new, finite observations (oldest first)."""

    def service(self, now_s: float) -> None:
        """Periodic duties: our HEARTBEAT (1 Hz), request timeouts, rate checks."""

    def send_setpoint(self, cmd: Command, now_s: float) -> bool:
        """Body rates (rad/s FRD) + normalised thrust, as this autopilot reads them. Returns
        False (and sends nothing) for a non-finite command."""

    def send_position_target(self, sp: "VelocitySetpoint | PositionSetpoint", now_s: float) -> bool:
        """A baseline's target (offboard.baselines.setpoints, already inside its envelope) as
        SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED (position_target_fields). Returns
        False (and sends nothing) for a non-finite one; counted like send_setpoint."""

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
