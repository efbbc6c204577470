"""The emulated autopilot's shared machinery on top of `sitl.vehicle.Vehicle`.

`AutopilotBase` holds the state every flavour has (mode, arming, home, hold setpoint, landed
state, the position-estimate error, events and the outbox) and the plumbing: command routing,
mode changes, arming and disarming, parameters (sitl.params), RTL/landing (sitl.return_land)
and the 100 Hz tick skeleton. The flavours (sitl.px4, sitl.ardupilot) define the modes, the
rules and what each mode flies; there is no branching on the flavour's name here.

Messages in are pymavlink message objects; messages out are appended to `self.outbox` (the
endpoint encodes and sends them). Per-tick code never raises: hostile input is counted in
`self.rejected` and dropped. Frames: NED world (the EKF origin is the world origin), FRD body,
SI units, radians.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.options import SimOptions
from sitl.params import ParamCodec, ParamTable
from sitl.estimate_error import EstimateError
from sitl.position_control import PX4_CASCADE, CascadeGains, PositionController, yaw_of
from sitl.position_target import FRAME_LOCAL_NED, PositionTarget, parse_target
from sitl.protocol import (LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF,
                           MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED, SEV_CRITICAL,
                           SEV_INFO,
                           finite)
from sitl.readiness import Readiness
from sitl.return_land import ReturnAndLand
from sitl.vehicle import Vehicle

HOLD_FAULT_DESCENT_M_S = 1.0   # SimOptions.hold_fault: how fast the failing hold sinks
RC_MID_US = 1500


class AutopilotBase:
    """Shared state machine plumbing; the flavours define modes, rules and the flying."""

    MAV_AUTOPILOT = 0
    flavour = "base"
    MODES: dict[str, Any] = {}
    ALIASES: dict[str, str] = {}
    LAND_MODE = "LAND"                  # what MAV_CMD_NAV_LAND switches to
    RTL_MODE = "RTL"                    # what MAV_CMD_NAV_RETURN_TO_LAUNCH switches to
    UNKNOWN_MODE_RESULT = MAV_RESULT_DENIED   # DO_SET_MODE with a mode number it does not know
    TAKEOFF_STATE_MODES: tuple[str, ...] = ()   # EXTENDED_SYS_STATE says TAKEOFF in these
    LANDING_STATE_MODES: tuple[str, ...] = ()   # ... and LANDING in these
    RTL_LANDING_STATE_MODES: tuple[str, ...] = ()   # ... and LANDING in these once RTL lands
    # endpoint rules of the flavour
    DEFAULT_RATES_US: dict[str, int] = {"HEARTBEAT": 1_000_000}
    INTERVAL_P3_MUST_BE_ZERO = False    # SET_MESSAGE_INTERVAL param3 (response target) must be 0
    CAPABILITIES = 0                    # AUTOPILOT_VERSION.capabilities
    SW_VERSION = 0                      # AUTOPILOT_VERSION.flight_sw_version
    RTL_LANDING_TEXT: str | None = None
    # messages this flavour sends when asked (SET_MESSAGE_INTERVAL / REQUEST_MESSAGE)
    STREAMS: frozenset[str] = frozenset({
        "HEARTBEAT", "ATTITUDE", "ATTITUDE_QUATERNION", "HIGHRES_IMU", "LOCAL_POSITION_NED",
        "ODOMETRY", "SYS_STATUS", "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "HOME_POSITION",
        "ATTITUDE_TARGET", "GPS_GLOBAL_ORIGIN", "GPS_RAW_INT", "RC_CHANNELS"})
    BOOT_POSITION_DELAY_S = 0.0         # sim seconds from boot to a position estimate
    BOOT_HEADING_DELAY_S = 0.0          # ... and to a heading reference (sitl.readiness)
    FAKE_POSITION_WITHOUT_GPS = False   # without a GPS, a held local position is still sent (sitl.messages)
    DEFAULT_RC_RATES_US: dict[str, int] = {}   # streams added to the defaults when RC is present
    BUMPLESS_Z = False                  # keep the vertical integrator across mode changes
    # SET_POSITION_TARGET_LOCAL_NED rules (sitl.position_target) and the cascade that flies it
    CASCADE: CascadeGains = PX4_CASCADE
    TARGET_PER_AXIS_MASK = True
    TARGET_FRAMES: frozenset[int] = frozenset({FRAME_LOCAL_NED})
    TARGET_BODY_POSITIONS = True
    TARGET_FRAME_REFUSAL: str | None = None   # STATUSTEXT for an unsupported frame ({} = frame)

    def __init__(self, vehicle: Vehicle, rng: Any, system_id: int = 1, params: dict | None = None,
                 options: SimOptions | None = None):
        self.opts = options or SimOptions()
        d = self.opts.boot_position_delay_s
        h = self.BOOT_HEADING_DELAY_S
        self.ready = Readiness(self.BOOT_POSITION_DELAY_S, h) if d is None else Readiness(d, min(d, h))
        if not self.opts.gps:
            self.ready = Readiness(0.0, gps=False, **({} if d is None else {"align_s": d}))
        self.rc_present = self.opts.rc_present
        self.v = vehicle
        self.rng = rng
        self.sysid = system_id
        self.compid = 1
        self.outbox: list[Any] = []
        self.events: list[tuple[float, str]] = []
        self.t_s = 0.0
        self.armed = False
        self.mode = self.boot_mode()
        self.rejected = 0
        self.param_table = ParamTable(self.flavour, self.default_params(), params, self.param_codec())
        self.params = self.param_table.params
        self.pos = PositionController(vehicle, self.hover_param)
        self.rtl = ReturnAndLand(self, self.RTL_LANDING_TEXT, SEV_INFO)
        self.home_ned: tuple[float, float, float] = vehicle.body.pos_ned_m
        self.hold_sp: tuple[float, float, float] = self.home_ned
        self.yaw_sp = yaw_of(vehicle.body.q_wxyz)
        self.last_sp_t = -1e9          # last accepted attitude setpoint
        self.stream_start_t = -1e9     # start of the current uninterrupted setpoint stream
        self.landed_since = 0.0
        self.armed_t = 0.0
        self.took_off = False
        self.landed_state = LANDED_ON_GROUND
        self.estimate = EstimateError(self.opts.estimate_errors, self.flavour, vehicle, rng)
        self.wander = self.estimate.pos_ned_m
        self.target: PositionTarget | None = None   # last accepted position/velocity target
        self.target_t = -1e9                        # when it arrived (sim s)
        self.external_flown = False                 # setpoints of a client have flown the vehicle

    # --- hooks for flavours -------------------------------------------------------------
    def boot_mode(self) -> str:
        raise NotImplementedError

    def default_params(self) -> dict[str, tuple[float, int]]:
        """name -> (default value, MAV_PARAM_TYPE), in the order PARAM_REQUEST_LIST sends them."""
        raise NotImplementedError

    def param_codec(self) -> ParamCodec:
        return ParamCodec()

    def hover_param(self) -> float:
        raise NotImplementedError

    def custom_mode(self) -> int:
        raise NotImplementedError

    def base_mode(self) -> int:
        raise NotImplementedError

    def mode_from_custom(self, main: int, sub: int) -> str | None:
        raise NotImplementedError

    def mode_from_set_mode(self, custom_mode: int) -> str | None:
        """The mode a SET_MODE message's custom_mode asks for (None: unknown)."""
        raise NotImplementedError

    def request_mode(self, mode: str, command: int, msg: Any) -> None:
        raise NotImplementedError

    def do_arm(self, arm: bool, force: bool, command: int, msg: Any) -> None:
        raise NotImplementedError

    def do_takeoff(self, p: list[float], command: int, msg: Any) -> None:
        raise NotImplementedError

    def handle_attitude_target(self, msg: Any) -> None:
        raise NotImplementedError

    def accept_position_target(self, target: PositionTarget) -> None:
        """The flavour's rules once a SET_POSITION_TARGET_LOCAL_NED parsed (modes, signal)."""
        raise NotImplementedError

    def fly(self, dt: float) -> str:
        """One armed tick of the current mode; returns the mode it flew in."""
        raise NotImplementedError

    def auto_disarm(self, mode: str) -> None:
        """The flavour's landed-and-idle disarm rule, after the tick flew `mode`."""
        raise NotImplementedError

    def rtl_altitude_d(self) -> float:
        """The NED down coordinate (m) RTL returns at, decided when RTL starts."""
        raise NotImplementedError

    def land_speed_m_s(self, hagl_m: float) -> float:
        """Descent speed (m/s) of LAND and of RTL's landing at a height above ground (m)."""
        raise NotImplementedError

    def on_mode_entered(self, mode: str) -> None:
        pass

    def update_boot(self) -> None:
        """Boot progress messages (STATUSTEXT) of the flavour; the base has none."""

    def rc_input(self) -> tuple[int, tuple[int, ...], int] | None:
        """RC_CHANNELS as (chancount, chan1..18_raw us, rssi); None: not sent. A transmitter
        with its sticks centred: 16 channels at 1500 us, RSSI unknown (255); none: nothing."""
        if not self.rc_present:
            return None
        return 16, (RC_MID_US,) * 16 + (0, 0), 255

    def system_status(self) -> int:
        """HEARTBEAT.system_status: ACTIVE while armed, else STANDBY (CRITICAL: the endpoint)."""
        return mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY

    # --- helpers --------------------------------------------------------------------------
    def p(self, name: str) -> float:
        return self.params[name].value

    def event(self, text: str, severity: int | None = None) -> None:
        self.events.append((round(self.t_s, 6), text))
        if severity is not None:
            self.outbox.append(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))

    def statustext(self, severity: int, text: str) -> None:
        """A STATUSTEXT that is not an event (the autopilot's own wording)."""
        self.outbox.append(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))

    def ack(self, command: int, result: int, msg: Any = None) -> None:
        ts = getattr(msg, "get_srcSystem", lambda: 0)() if msg is not None else 0
        tc = getattr(msg, "get_srcComponent", lambda: 0)() if msg is not None else 0
        self.outbox.append(mavlink.MAVLink_command_ack_message(command, result, 0, 0, ts, tc))
        if result != MAV_RESULT_ACCEPTED:
            self.events.append((round(self.t_s, 6), f"command {command} refused: result {result}"))

    def set_mode(self, mode: str, reason: str = "") -> None:
        if mode == self.mode:
            return
        old = self.mode
        self.mode = mode
        self.pos.reset(keep_z=self.BUMPLESS_Z)
        x = self.v.body.x
        self.hold_sp = (x[0], x[1], x[2])
        self.yaw_sp = yaw_of(self.v.body.q_wxyz)
        self.event(f"mode {old} -> {mode}" + (f" ({reason})" if reason else ""))
        self.on_mode_entered(mode)

    def arm(self, reason: str) -> None:
        self.armed = True
        self.armed_t = self.t_s
        self.took_off = False
        self.v.motors_on = True
        self.v.reset_loop()
        self.pos.reset()
        x = self.v.body.x
        self.home_ned = (x[0], x[1], x[2])
        self.hold_sp = self.home_ned
        self.yaw_sp = yaw_of(self.v.body.q_wxyz)
        self.event(f"armed ({reason})")

    def disarm(self, reason: str, severity: int | None = SEV_INFO) -> None:
        if not self.armed:
            return
        self.armed = False
        self.v.motors_on = False
        self.v.reset_loop()
        self.event(f"disarmed ({reason})")
        if severity is not None:
            self.statustext(severity, f"Disarmed by {reason}")

    def idle_on_ground(self) -> None:
        """Motors at idle where the vehicle rests."""
        self.v.set_attitude(self.v.body.q_wxyz, 0.0)

    # --- position / velocity targets ---------------------------------------------------------
    def handle_position_target(self, msg: Any) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: parse with the flavour's rules, then its hook."""
        x = self.v.body.x
        t = parse_target(msg, self.TARGET_PER_AXIS_MASK, self.TARGET_FRAMES, (x[0], x[1], x[2]),
                         yaw_of(self.v.body.q_wxyz), self.TARGET_BODY_POSITIONS)
        if t is None:
            self.rejected += 1
            if self.TARGET_FRAME_REFUSAL and msg.coordinate_frame not in self.TARGET_FRAMES:
                self.statustext(SEV_CRITICAL, self.TARGET_FRAME_REFUSAL.format(msg.coordinate_frame))
            return
        self.accept_position_target(t)

    def fly_target(self, dt: float) -> None:
        """One tick of the cascade on the last target (heading held, set or turned at a rate)."""
        t = self.target
        if t is None:
            return
        if t.yaw_rad is not None:
            self.yaw_sp = t.yaw_rad
        elif t.yaw_rate_rad_s is not None:
            self.yaw_sp = math.remainder(self.yaw_sp + t.yaw_rate_rad_s * dt, 2.0 * math.pi)
        self.pos.track(dt, t.pos_ned_m, t.vel_ned_m_s, self.yaw_sp, self.CASCADE, self.wander,
                       self.estimate.vel_ned_m_s)

    # --- commands (COMMAND_LONG / COMMAND_INT, SET_MODE) -------------------------------------------
    def handle_command(self, command: int, p: list[float], msg: Any) -> None:
        """Arm/disarm, DO_SET_MODE, NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH; others UNSUPPORTED."""
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if not finite(p[0]) or p[0] not in (0.0, 1.0):
                self.ack(command, MAV_RESULT_DENIED, msg)
                return
            self.do_arm(p[0] == 1.0, finite(p[1]) and int(p[1]) == 21196, command, msg)
        elif command == mavlink.MAV_CMD_DO_SET_MODE:
            if not finite(p[0], p[1]) or not (int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
                self.ack(command, MAV_RESULT_DENIED, msg)
                return
            sub = int(p[2]) if finite(p[2]) else 0
            mode = self.mode_from_custom(int(p[1]), sub)
            if mode is None:
                self.ack(command, self.UNKNOWN_MODE_RESULT, msg)
                return
            self.request_mode(mode, command, msg)
        elif command == mavlink.MAV_CMD_NAV_TAKEOFF:
            self.do_takeoff(p, command, msg)
        elif command == mavlink.MAV_CMD_NAV_LAND:
            self.request_mode(self.LAND_MODE, command, msg)
        elif command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.request_mode(self.RTL_MODE, command, msg)
        else:
            self.ack(command, MAV_RESULT_UNSUPPORTED, msg)

    def pilot_set_mode(self, name: str) -> None:
        """RC stand-in: the pilot flips the mode switch (no refusals; raises ValueError on a bad name)."""
        key = name.upper()
        key = self.ALIASES.get(key, key)
        if key not in self.MODES:
            raise ValueError(f"unknown {self.flavour} mode {name!r}; known: {sorted(self.MODES)}")
        self.rc_present = True       # a pilot with a transmitter, sticks centred
        self.set_mode(key, "pilot")

    def handle_param(self, msg: Any, mtype: str) -> None:
        self.param_table.handle(self, msg, mtype)

    # --- per-tick plumbing ---------------------------------------------------------------------
    def tick(self, dt: float) -> None:
        """The 100 Hz autopilot tick: boot progress, estimate error, the mode's flying, landed
        state, disarm."""
        self.update_boot()
        self.update_wander(dt)
        if not self.armed:
            self.update_landed()
            return
        self.external_flown = self.external_flown or self.last_sp_t > 0.0 or self.target_t > 0.0
        if self.opts.hold_fault == self.mode and self.external_flown and not self.v.landed:
            # the injected failing hold: sink at a steady rate, holding the horizontal position
            x = self.v.body.x
            self.pos.run(dt, (self.hold_sp[0], self.hold_sp[1], x[2]), self.yaw_sp, vz_sp=HOLD_FAULT_DESCENT_M_S)
            mode = self.mode
        else:
            mode = self.fly(dt)
        self.update_landed()
        self.auto_disarm(mode)

    def update_wander(self, dt: float) -> None:
        """The estimate's error (sitl.estimate_error): position, velocity, heading."""
        self.estimate.step(dt, self.t_s)

    def update_landed(self) -> None:
        v = self.v
        if v.landed or (v.on_ground and not self.armed):
            self.landed_state = LANDED_ON_GROUND
        elif self.mode in self.TAKEOFF_STATE_MODES or (self.landed_state == LANDED_TAKEOFF and v.body.x[5] < -0.2):
            self.landed_state = LANDED_TAKEOFF
        elif self.mode in self.LANDING_STATE_MODES or (self.mode in self.RTL_LANDING_STATE_MODES and self.rtl.landing):
            self.landed_state = LANDED_LANDING
        else:
            self.landed_state = LANDED_IN_AIR
        if not v.on_ground and not self.took_off and self.armed and v.body.x[2] < v.ground_d_m - 0.3:
            self.took_off = True
            self.event("takeoff detected")


def make_autopilot(name: str, vehicle: Vehicle, rng: Any, system_id: int = 1,
                   params: dict | None = None, options: SimOptions | None = None) -> AutopilotBase:
    """The emulated autopilot of flavour 'px4' or 'ardupilot'."""
    from sitl.ardupilot import ArduPilotAutopilot
    from sitl.px4 import Px4Autopilot

    flavours: dict[str, type[AutopilotBase]] = {"px4": Px4Autopilot, "ardupilot": ArduPilotAutopilot}
    if name not in flavours:
        raise ValueError(f"unknown autopilot flavour {name!r}; choose 'px4' or 'ardupilot'")
    return flavours[name](vehicle, rng, system_id, params, options)
