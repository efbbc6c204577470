"""PX4-like and ArduPilot-like autopilot behaviour on top of `sitl.vehicle.Vehicle`.

Modes, arming and its refusals, the offboard/guided setpoint rules, failsafes, parameters and
the autopilot's own cascaded position/altitude hold (position -> velocity -> acceleration ->
attitude + collective, fed to the vehicle's inner loop). Messages in are pymavlink message
objects; messages out are appended to `self.outbox` (the server encodes and sends them).
Per-tick code never raises: hostile input is counted in `self.rejected` and dropped.

Frames: NED world (the EKF origin is the world origin), FRD body, SI units, radians.
"""

from __future__ import annotations

import math
import struct
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.frames import rot_to_quat
from sitl.vehicle import Vehicle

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


def _finite(*v: float) -> bool:
    for a in v:
        if not isinstance(a, (int, float)) or not math.isfinite(a):
            return False
    return True


def _yaw_of(q: tuple[float, float, float, float]) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _q_from_b3_yaw(b3: tuple[float, float, float], yaw: float) -> tuple[float, float, float, float]:
    """Attitude whose body z axis (down) is b3 (unit, NED) with heading yaw (PX4's bodyzToAttitude)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    # body x projected: c = (cos yaw, sin yaw, 0); b2 = b3 x c normalised; b1 = b2 x b3
    b2 = (b3[1] * 0.0 - b3[2] * sy, b3[2] * cy - b3[0] * 0.0, b3[0] * sy - b3[1] * cy)
    n = math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2) or 1.0
    b2 = (b2[0] / n, b2[1] / n, b2[2] / n)
    b1 = (b2[1] * b3[2] - b2[2] * b3[1], b2[2] * b3[0] - b2[0] * b3[2], b2[0] * b3[1] - b2[1] * b3[0])
    # R columns are b1, b2, b3 (row-major 9-tuple)
    return rot_to_quat((b1[0], b2[0], b3[0], b1[1], b2[1], b3[1], b1[2], b2[2], b3[2]))


class PositionController:
    """The autopilot's own cascade: position P -> velocity PI -> acceleration -> tilt + collective.

    The collective uses the autopilot's *belief* (its hover parameter, linear in thrust); the
    vertical velocity integrator absorbs the difference to the true curve, as on the real ones.
    """

    def __init__(self, vehicle: Vehicle, hover_param: Callable[[], float], tilt_max_rad: float = 0.6):
        self.v = vehicle
        self.hover_param = hover_param
        self.tilt_max = tilt_max_rad
        self.kp_xy, self.kv_xy, self.ki_xy = 0.95, 1.8, 0.4
        self.kp_z, self.kv_z, self.ki_z = 1.0, 4.0, 2.0
        self.vmax_xy, self.vmax_up, self.vmax_dn = 5.0, 3.0, 1.5
        self.i_xy = [0.0, 0.0]
        self.i_z = 0.0

    def reset(self) -> None:
        self.i_xy = [0.0, 0.0]
        self.i_z = 0.0

    def _collective(self, dt: float, vz_sp: float, vz: float, az_ff: float = 0.0) -> float:
        """Upward specific force demand (m/s^2) from a vertical-velocity setpoint (NED, m/s)."""
        e = vz_sp - vz
        self.i_z = max(-6.0, min(6.0, self.i_z + self.ki_z * e * dt))
        az = self.kv_z * e + self.i_z + az_ff   # NED down acceleration demand
        g = self.v.p.body.gravity_m_s2
        return max(0.5, min(2.0 * g, g - az))

    def _thrust_norm(self, up_m_s2: float, cos_tilt: float) -> float:
        g = self.v.p.body.gravity_m_s2
        return max(0.05, min(1.0, self.hover_param() * up_m_s2 / g / max(0.5, cos_tilt)))

    def run(self, dt: float, pos_sp: tuple[float, float, float] | None, yaw_sp: float,
            vz_sp: float | None = None, hold_xy: bool = True) -> None:
        """Hold pos_sp (NED, m); vz_sp (m/s, NED) overrides the vertical position loop.
        hold_xy False: level attitude (ArduPilot ALT_HOLD / guided timeout), no horizontal hold."""
        x = self.v.body.x
        pos, vel = (x[0], x[1], x[2]), (x[3], x[4], x[5])
        if vz_sp is None:
            vz_sp = 0.0 if pos_sp is None else self.kp_z * (pos_sp[2] - pos[2])
            vz_sp = max(-self.vmax_up, min(self.vmax_dn, vz_sp))
        up = self._collective(dt, vz_sp, vel[2])
        if hold_xy and pos_sp is not None:
            vn = self.kp_xy * (pos_sp[0] - pos[0])
            ve = self.kp_xy * (pos_sp[1] - pos[1])
            s = math.hypot(vn, ve)
            if s > self.vmax_xy:
                vn, ve = vn * self.vmax_xy / s, ve * self.vmax_xy / s
            en, ee = vn - vel[0], ve - vel[1]
            self.i_xy[0] = max(-2.0, min(2.0, self.i_xy[0] + self.ki_xy * en * dt))
            self.i_xy[1] = max(-2.0, min(2.0, self.i_xy[1] + self.ki_xy * ee * dt))
            an = self.kv_xy * en + self.i_xy[0]
            ae = self.kv_xy * ee + self.i_xy[1]
            lim = up * math.tan(self.tilt_max)
            a = math.hypot(an, ae)
            if a > lim:
                an, ae = an * lim / a, ae * lim / a
        else:
            an = ae = 0.0
        # body z (down) along -(specific force): f = (an, ae, -up) -> b3 = (-an, -ae, up)/|.|
        n = math.sqrt(an * an + ae * ae + up * up)
        b3 = (-an / n, -ae / n, up / n)
        q = _q_from_b3_yaw(b3, yaw_sp)
        cos_tilt = b3[2]
        self.v.set_attitude(q, self._thrust_norm(n, 1.0) if hold_xy else self._thrust_norm(up, cos_tilt))

    def thrust_for_climb(self, dt: float, vz_sp: float) -> float:
        """Collective (0..1) that tracks a vertical velocity (NED, m/s) at the current tilt."""
        x = self.v.body.x
        up = self._collective(dt, vz_sp, x[5])
        cos_tilt = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])
        return self._thrust_norm(up, cos_tilt)


class Param:
    __slots__ = ("name", "value", "ptype")

    def __init__(self, name: str, value: float, ptype: int):
        self.name, self.value, self.ptype = name, value, ptype


class AutopilotBase:
    """Shared state machine plumbing; the flavours define modes and rules."""

    MAV_AUTOPILOT = 0
    flavour = "base"

    def __init__(self, vehicle: Vehicle, rng: Any, system_id: int = 1, params: dict | None = None):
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
        self.params: dict[str, Param] = {}
        for name, (val, ptype) in self.default_params().items():
            self.params[name] = Param(name, float(val), ptype)
        self._param_names = list(self.params)
        for k, val in (params or {}).items():
            if k not in self.params:
                raise ValueError(f"unknown {self.flavour} parameter {k!r}")
            self.params[k].value = float(val)
        self.pos = PositionController(vehicle, self.hover_param)
        self.home_ned: tuple[float, float, float] = vehicle.body.pos_ned_m
        self.hold_sp: tuple[float, float, float] = self.home_ned
        self.yaw_sp = _yaw_of(vehicle.body.q_wxyz)
        self.last_sp_t = -1e9          # last accepted attitude setpoint
        self.stream_start_t = -1e9     # start of the current uninterrupted setpoint stream
        self.landed_since = 0.0
        self.armed_t = 0.0
        self.took_off = False
        self.landed_state = LANDED_ON_GROUND
        self.wander = [0.0, 0.0, 0.0]
        self.reboot_requested = False
        self.requested_once: list[int] = []   # message ids to send once (REQUEST_MESSAGE)

    # --- hooks for flavours -------------------------------------------------------------
    def boot_mode(self) -> str:
        raise NotImplementedError

    def default_params(self) -> dict[str, tuple[float, int]]:
        raise NotImplementedError

    def hover_param(self) -> float:
        raise NotImplementedError

    # --- helpers --------------------------------------------------------------------------
    def p(self, name: str) -> float:
        return self.params[name].value

    def event(self, text: str, severity: int | None = None) -> None:
        self.events.append((round(self.t_s, 6), text))
        if severity is not None:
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
        self.pos.reset()
        x = self.v.body.x
        self.hold_sp = (x[0], x[1], x[2])
        self.yaw_sp = _yaw_of(self.v.body.q_wxyz)
        self.event(f"mode {old} -> {mode}" + (f" ({reason})" if reason else ""))
        self.on_mode_entered(mode)

    def on_mode_entered(self, mode: str) -> None:
        pass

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
        self.yaw_sp = _yaw_of(self.v.body.q_wxyz)
        self.event(f"armed ({reason})")

    def disarm(self, reason: str, severity: int | None = SEV_INFO) -> None:
        if not self.armed:
            return
        self.armed = False
        self.v.motors_on = False
        self.v.reset_loop()
        self.event(f"disarmed ({reason})")
        if severity is not None:
            self.outbox.append(mavlink.MAVLink_statustext_message(severity, f"Disarmed by {reason}".encode()[:50]))

    # --- commands (COMMAND_LONG / COMMAND_INT, SET_MODE) -------------------------------------------
    def handle_command(self, command: int, p: list[float], msg: Any) -> None:
        """Arm/disarm, DO_SET_MODE, NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH; others UNSUPPORTED."""
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if not _finite(p[0]) or p[0] not in (0.0, 1.0):
                self.ack(command, MAV_RESULT_DENIED, msg)
                return
            self.do_arm(p[0] == 1.0, _finite(p[1]) and int(p[1]) == 21196, command, msg)
        elif command == mavlink.MAV_CMD_DO_SET_MODE:
            if not _finite(p[0], p[1]) or not (int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
                self.ack(command, MAV_RESULT_DENIED, msg)
                return
            sub = int(p[2]) if _finite(p[2]) else 0
            mode = self.mode_from_custom(int(p[1]), sub)
            if mode is None:
                self.ack(command, MAV_RESULT_DENIED if self.flavour == "px4" else MAV_RESULT_FAILED, msg)
                return
            self.request_mode(mode, command, msg)
        elif command == mavlink.MAV_CMD_NAV_TAKEOFF:
            self.do_takeoff(p, command, msg)
        elif command == mavlink.MAV_CMD_NAV_LAND:
            self.request_mode("AUTO.LAND" if self.flavour == "px4" else "LAND", command, msg)
        elif command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.request_mode("AUTO.RTL" if self.flavour == "px4" else "RTL", command, msg)
        else:
            self.ack(command, MAV_RESULT_UNSUPPORTED, msg)

    def pilot_set_mode(self, name: str) -> None:
        """RC stand-in: the pilot flips the mode switch (no refusals; raises ValueError on a bad name)."""
        key = name.upper()
        key = self.ALIASES.get(key, key)  # type: ignore[attr-defined]
        if key not in self.MODES:  # type: ignore[attr-defined]
            raise ValueError(f"unknown {self.flavour} mode {name!r}; known: {sorted(self.MODES)}")  # type: ignore[attr-defined]
        self.set_mode(key, "pilot")

    # --- parameters --------------------------------------------------------------------------
    def encode_param(self, p: Param) -> float:
        return p.value

    def decode_param(self, p: Param, value: float, ptype: int) -> float | None:
        return value

    def param_value_msg(self, p: Param) -> Any:
        idx = self._param_names.index(p.name)
        return mavlink.MAVLink_param_value_message(p.name.encode(), self.encode_param(p), p.ptype,
                                                   len(self._param_names), idx)

    def handle_param(self, msg: Any, mtype: str) -> None:
        if mtype == "PARAM_REQUEST_LIST":
            for name in self._param_names:
                self.outbox.append(self.param_value_msg(self.params[name]))
            return
        pid = msg.param_id
        if isinstance(pid, bytes):
            pid = pid.decode("ascii", "replace")
        pid = pid.rstrip("\x00")
        if mtype == "PARAM_REQUEST_READ":
            p = self.params.get(pid)
            if p is None and 0 <= msg.param_index < len(self._param_names) and not pid:
                p = self.params[self._param_names[msg.param_index]]
            elif p is None and msg.param_index >= 0 and msg.param_index < len(self._param_names):
                p = self.params[self._param_names[msg.param_index]]
            if p is not None:
                self.outbox.append(self.param_value_msg(p))
            return
        # PARAM_SET
        p = self.params.get(pid)
        if p is None:
            self.rejected += 1
            return
        val = self.decode_param(p, msg.param_value, msg.param_type)
        if val is None or not math.isfinite(val):
            self.rejected += 1
            return
        p.value = val
        self.event(f"param {pid} = {val:g}")
        self.outbox.append(self.param_value_msg(p))

    # --- per-tick plumbing ---------------------------------------------------------------------
    def update_wander(self, dt: float) -> None:
        """Ornstein-Uhlenbeck error of the position estimate (m, NED)."""
        sh, sv = self.v.p.pos_wander_std_m
        if sh <= 0.0 and sv <= 0.0:
            return
        a = dt / self.v.p.pos_wander_tau_s
        k = math.sqrt(2.0 * a)
        w = self.wander
        g = self.rng.gauss
        w[0] += -a * w[0] + sh * k * g(0.0, 1.0)
        w[1] += -a * w[1] + sh * k * g(0.0, 1.0)
        w[2] += -a * w[2] + sv * k * g(0.0, 1.0)

    def update_landed(self) -> None:
        v = self.v
        if v.landed or (v.on_ground and not self.armed):
            self.landed_state = LANDED_ON_GROUND
        elif self.mode in ("AUTO.TAKEOFF",) or (self.landed_state == LANDED_TAKEOFF and v.body.x[5] < -0.2):
            self.landed_state = LANDED_TAKEOFF
        elif self.mode in ("AUTO.LAND", "LAND") or (self.mode == "AUTO.RTL" and getattr(self, "_rtl_landing", False)):
            self.landed_state = LANDED_LANDING
        else:
            self.landed_state = LANDED_IN_AIR
        if not v.on_ground and not self.took_off and self.armed and v.body.x[2] < v.ground_d_m - 0.3:
            self.took_off = True
            self.event("takeoff detected")


class Px4Autopilot(AutopilotBase):
    """PX4 1.18 as observed: commander mode rules, offboard signal, failsafe to AUTO.RTL."""

    MAV_AUTOPILOT = mavlink.MAV_AUTOPILOT_PX4
    flavour = "px4"
    # name -> (main, sub)
    MODES: dict[str, tuple[int, int]] = {
        "MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0), "AUTO.READY": (4, 1),
        "AUTO.TAKEOFF": (4, 2), "AUTO.LOITER": (4, 3), "AUTO.MISSION": (4, 4), "AUTO.RTL": (4, 5),
        "AUTO.LAND": (4, 6), "ACRO": (5, 0), "OFFBOARD": (6, 0), "STABILIZED": (7, 0),
    }
    ALIASES = {"LOITER": "AUTO.LOITER", "HOLD": "AUTO.LOITER", "RTL": "AUTO.RTL", "LAND": "AUTO.LAND",
               "TAKEOFF": "AUTO.TAKEOFF", "MISSION": "AUTO.MISSION", "POSITION": "POSCTL",
               "ALTITUDE": "ALTCTL"}
    ARMABLE = ("MANUAL", "ALTCTL", "POSCTL", "AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.MISSION",
               "ACRO", "OFFBOARD", "STABILIZED", "AUTO.READY")

    def boot_mode(self) -> str:
        return "AUTO.LOITER"

    def default_params(self) -> dict[str, tuple[float, int]]:
        R, I = MAV_PARAM_TYPE_REAL32, MAV_PARAM_TYPE_INT32
        return {
            "MPC_THR_HOVER": (0.5, R), "COM_OF_LOSS_T": (1.0, R), "COM_OBL_RC_ACT": (0, I),
            "COM_RC_IN_MODE": (1, I), "NAV_DLL_ACT": (0, I), "COM_ARM_WO_GPS": (1, I),
            "MIS_TAKEOFF_ALT": (2.5, R), "COM_DISARM_LAND": (2.0, R), "COM_DISARM_PRFLT": (10.0, R),
            "MPC_LAND_SPEED": (0.7, R), "MPC_TKO_SPEED": (1.5, R), "RTL_RETURN_ALT": (60.0, R),
            "RTL_DESCEND_ALT": (30.0, R), "RTL_CONE_ANG": (45, I), "MPC_TILTMAX_AIR": (45.0, R),
            "MAV_SYS_ID": (self.sysid, I), "SYS_AUTOSTART": (10040, I), "MPC_USE_HTE": (1, I),
        }

    def hover_param(self) -> float:
        return self.p("MPC_THR_HOVER")

    # PX4 sends INT32 parameters bytewise (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
    def encode_param(self, p: Param) -> float:
        if p.ptype == MAV_PARAM_TYPE_INT32:
            return struct.unpack("<f", struct.pack("<i", int(p.value)))[0]
        return p.value

    def decode_param(self, p: Param, value: float, ptype: int) -> float | None:
        if p.ptype == MAV_PARAM_TYPE_INT32:
            try:
                iv = struct.unpack("<i", struct.pack("<f", value))[0]
            except (OverflowError, struct.error):
                return None
            # a client that sent a plain float (pymavlink users often do): accept small integers
            if abs(iv) > 10_000_000 and math.isfinite(value) and value == int(value):
                return float(int(value))
            return float(iv)
        return value

    def custom_mode(self) -> int:
        main, sub = self.MODES[self.mode]
        return (sub << 24) | (main << 16)

    def base_mode(self) -> int:
        b = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            b |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode not in ("MANUAL", "ACRO", "STABILIZED"):
            b |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.mode.startswith("AUTO") or self.mode == "OFFBOARD":
            b |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        return b

    def mode_from_custom(self, main: int, sub: int) -> str | None:
        for name, (m, s) in self.MODES.items():
            if m == main and (s == sub or (m != 4 and True)):
                if m == 4 and s != sub:
                    continue
                return name
        if main == 4 and sub == 0:
            return "AUTO.LOITER"
        return None

    def offboard_available(self) -> bool:
        """Setpoints streamed with gaps < 0.5 s (> 2 Hz) for >= 1 s and not timed out."""
        t = self.t_s
        return (t - self.last_sp_t) <= self.p("COM_OF_LOSS_T") and t - self.stream_start_t >= 1.0

    # --- commands --------------------------------------------------------------------------
    def request_mode(self, mode: str, command: int, msg: Any) -> None:
        if mode == "OFFBOARD" and self.armed and not self.offboard_available():
            self.event("Switching to Offboard is currently not possible", SEV_CRITICAL)
            self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
            return
        if mode == "AUTO.TAKEOFF" and not self.armed:
            self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
            return
        self.set_mode(mode, "commanded")
        self.ack(command, MAV_RESULT_ACCEPTED, msg)

    def do_arm(self, arm: bool, force: bool, command: int, msg: Any) -> None:
        if arm:
            if self.armed:
                self.ack(command, MAV_RESULT_ACCEPTED, msg)
                return
            if self.mode == "OFFBOARD" and not self.offboard_available():
                self.event("Arming denied: Resolve system health failures first", SEV_CRITICAL)
                self.events.append((round(self.t_s, 6), "arming refused: no offboard signal"))
                self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
                return
            if self.mode not in self.ARMABLE:
                self.event("Arming denied: Resolve system health failures first", SEV_CRITICAL)
                self.events.append((round(self.t_s, 6), f"arming refused: mode {self.mode}"))
                self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
                return
            if self.v.crashed:
                self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
                return
            self.arm("external command")
            self.outbox.append(mavlink.MAVLink_statustext_message(SEV_INFO, b"Armed by external command"))
            self.ack(command, MAV_RESULT_ACCEPTED, msg)
        else:
            if not self.armed:
                self.ack(command, MAV_RESULT_ACCEPTED, msg)
                return
            if not self.v.landed and not force:
                self.event("Disarming denied: not landed", SEV_CRITICAL)
                self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
                return
            self.disarm("external command")
            self.ack(command, MAV_RESULT_ACCEPTED, msg)

    def do_takeoff(self, p: list[float], command: int, msg: Any) -> None:
        if not self.armed:
            self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
            return
        alt = p[6]
        if math.isfinite(alt):
            h = alt - HOME_ALT_AMSL_M       # PX4 takes param 7 as AMSL
        else:
            h = self.p("MIS_TAKEOFF_ALT")
        h = max(h, 1.0)
        x = self.v.body.x
        self.set_mode("AUTO.TAKEOFF", "commanded")
        self.hold_sp = (x[0], x[1], self.v.ground_d_m - h)
        if math.isfinite(p[3]):
            self.yaw_sp = p[3]
        self.ack(command, MAV_RESULT_ACCEPTED, msg)
        self.outbox.append(mavlink.MAVLink_statustext_message(SEV_INFO, f"Using minimum takeoff altitude: {h:.2f} m".encode()))

    def handle_attitude_target(self, msg: Any) -> None:
        m = msg.type_mask
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        if not _finite(msg.thrust, *rates):
            self.rejected += 1
            return
        att_ignored = bool(m & TM_ATTITUDE_IGNORE)
        q = tuple(msg.q)
        if not att_ignored:
            if not _finite(*q) or abs(math.sqrt(sum(a * a for a in q)) - 1.0) > 1e-2:
                self.rejected += 1
                return
        elif (m & TM_RATES) == TM_RATES:
            self.rejected += 1          # nothing to follow
            return
        t = self.t_s
        if t - self.last_sp_t > 0.5:
            self.stream_start_t = t
        self.last_sp_t = t
        thrust = self._last_thrust if m & TM_THROTTLE_IGNORE else min(1.0, max(0.0, msg.thrust))
        self._last_thrust = thrust
        if self.mode != "OFFBOARD" or not self.armed:
            return
        if att_ignored:
            r = tuple(0.0 if m & (1 << i) else rates[i] for i in range(3))
            self.v.set_rates(r, thrust)
        else:
            self.v.set_attitude(q, thrust, tuple(0.0 if m & (1 << i) else rates[i] for i in range(3)))

    _last_thrust = 0.0
    _rtl_landing = False

    def on_mode_entered(self, mode: str) -> None:
        self._rtl_landing = False
        if mode == "AUTO.RTL":
            x = self.v.body.x
            d = math.hypot(x[0] - self.home_ned[0], x[1] - self.home_ned[1])
            cone = math.radians(max(1.0, min(89.0, self.p("RTL_CONE_ANG"))))
            need = min(self.p("RTL_RETURN_ALT"), d / math.tan(cone))
            alt = max(self.home_ned[2] - x[2], need)
            self._rtl_alt_d = self.home_ned[2] - alt

    # --- 100 Hz tick --------------------------------------------------------------------------
    def tick(self, dt: float) -> None:
        t = self.t_s
        self.update_wander(dt)
        v = self.v
        x = v.body.x
        if not self.armed:
            self.update_landed()
            return
        mode = self.mode
        if mode == "OFFBOARD":
            if t - self.last_sp_t > self.p("COM_OF_LOSS_T"):
                self.event("No offboard signal", SEV_CRITICAL)
                # with no RC connected PX4 goes to RTL (COM_OBL_RC_ACT applies only with RC)
                self.set_mode("AUTO.RTL", "failsafe: offboard signal lost")
                self.outbox.append(mavlink.MAVLink_statustext_message(
                    SEV_CRITICAL, b"Failsafe activated: Autopilot disengaged, switching to RTL"))
        mode = self.mode
        if mode == "AUTO.TAKEOFF":
            vz = -self.p("MPC_TKO_SPEED") if x[2] > self.hold_sp[2] + 0.3 else None
            self.pos.run(dt, self.hold_sp, self.yaw_sp, vz_sp=vz)
            if abs(x[2] - self.hold_sp[2]) < 0.15:
                self.event("takeoff complete")
                sp = self.hold_sp
                self.set_mode("AUTO.LOITER", "takeoff complete")
                self.hold_sp = sp
        elif mode in ("AUTO.LOITER", "POSCTL", "AUTO.MISSION", "AUTO.READY"):
            if v.landed and self.hold_sp[2] >= v.ground_d_m - 0.05:
                v.set_attitude(v.body.q_wxyz, 0.0)      # idle on the ground
            else:
                self.pos.run(dt, self.hold_sp, self.yaw_sp)
        elif mode in ("ALTCTL", "STABILIZED", "MANUAL", "ACRO"):
            # sticks centred: level; ALTCTL holds height, the others hold the hover parameter
            if mode == "ALTCTL":
                self.pos.run(dt, self.hold_sp, self.yaw_sp, hold_xy=False)
            else:
                v.set_attitude(_q_from_b3_yaw((0.0, 0.0, 1.0), self.yaw_sp), self.hover_param())
        elif mode == "AUTO.RTL":
            home = self.home_ned
            if not self._rtl_landing:
                sp = (x[0], x[1], self._rtl_alt_d) if x[2] > self._rtl_alt_d + 0.5 else \
                    (home[0], home[1], self._rtl_alt_d)
                self.pos.run(dt, sp, self.yaw_sp)
                if math.hypot(x[0] - home[0], x[1] - home[1]) < 0.5 and abs(x[2] - self._rtl_alt_d) < 0.5:
                    self._rtl_landing = True
                    self.event("RTL: landing", SEV_INFO)
            else:
                self._land(dt, (home[0], home[1]))
        elif mode == "AUTO.LAND":
            self._land(dt, (self.hold_sp[0], self.hold_sp[1]))
        self.update_landed()
        # auto-disarm: landed for COM_DISARM_LAND, or never took off within COM_DISARM_PRFLT
        if v.landed:
            if self.landed_since <= 0.0:
                self.landed_since = t
            limit = self.p("COM_DISARM_LAND") if self.took_off else self.p("COM_DISARM_PRFLT")
            if limit > 0 and t - self.landed_since >= limit and mode != "AUTO.TAKEOFF":
                if self.took_off:
                    self.event("Landing detected", SEV_INFO)
                self.disarm("landing" if self.took_off else "auto preflight disarming")
        else:
            self.landed_since = 0.0

    def _land(self, dt: float, xy: tuple[float, float]) -> None:
        x = self.v.body.x
        if self.v.landed:
            self.v.set_attitude(self.v.body.q_wxyz, 0.0)
            return
        hagl = self.v.ground_d_m - x[2]
        vz = self.p("MPC_LAND_SPEED") if hagl < 10.0 else 1.5 * self.p("MPC_LAND_SPEED")
        self.pos.run(dt, (xy[0], xy[1], x[2]), self.yaw_sp, vz_sp=vz)


class ArduPilotAutopilot(AutopilotBase):
    """ArduCopter 4.7-dev as observed: guided attitude targets, GUID_OPTIONS, GUID_TIMEOUT."""

    MAV_AUTOPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    flavour = "ardupilot"
    MODES: dict[str, int] = {
        "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
        "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14, "AUTOTUNE": 15,
        "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "GUIDED_NOGPS": 20, "SMART_RTL": 21,
    }
    ALIASES = {"POSCTL": "LOITER", "HOLD": "LOITER", "ALTCTL": "ALT_HOLD", "OFFBOARD": "GUIDED"}
    ARMABLE = ("STABILIZE", "ACRO", "ALT_HOLD", "GUIDED", "LOITER", "POSHOLD", "GUIDED_NOGPS",
               "DRIFT", "SPORT", "THROW")

    def boot_mode(self) -> str:
        return "STABILIZE"

    def default_params(self) -> dict[str, tuple[float, int]]:
        R, I8, I16, I32 = MAV_PARAM_TYPE_REAL32, MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32
        return {
            "MOT_THST_HOVER": (0.39, R), "GUID_OPTIONS": (0, I32), "GUID_TIMEOUT": (3.0, R),
            "WPNAV_SPEED_UP": (250.0, R), "WPNAV_SPEED_DN": (150.0, R), "PILOT_SPEED_UP": (250, I16),
            "LAND_SPEED": (50, I16), "RTL_ALT": (1500, I32), "DISARM_DELAY": (10, I8),
            "ANGLE_MAX": (3000, I16), "FS_GCS_ENABLE": (0, I8), "ARMING_CHECK": (1, I32),
            "MAV_SYSID": (self.sysid, I16), "MAV_GCS_SYSID": (255, I16), "PILOT_TKOFF_ALT": (0.0, R),
            "MOT_HOVER_LEARN": (2, I8),
        }

    def hover_param(self) -> float:
        return self.p("MOT_THST_HOVER")

    def custom_mode(self) -> int:
        return self.MODES[self.mode]

    def base_mode(self) -> int:
        b = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.armed:
            b |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode in ("GUIDED", "GUIDED_NOGPS", "AUTO", "RTL", "LAND", "SMART_RTL"):
            b |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.mode in ("AUTO", "GUIDED"):
            b |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        return b

    def mode_from_custom(self, main: int, sub: int) -> str | None:
        for name, num in self.MODES.items():
            if num == main:
                return name
        return None

    def request_mode(self, mode: str, command: int, msg: Any) -> None:
        self.set_mode(mode, "commanded")
        self.ack(command, MAV_RESULT_ACCEPTED, msg)

    def on_mode_entered(self, mode: str) -> None:
        self._guided_kind = "pos"        # pos | att | level
        self._climb_d = self.v.body.x[2]
        if mode == "RTL":
            x = self.v.body.x
            self._rtl_alt_d = min(x[2], self.home_ned[2] - self.p("RTL_ALT") / 100.0)
            self._rtl_landing = False
        if mode in ("GUIDED", "GUIDED_NOGPS"):
            self.last_sp_t = -1e9

    _guided_kind = "pos"
    _rtl_landing = False
    _att_rates = (0.0, 0.0, 0.0)
    _att_thrust = 0.5
    _att_q: tuple | None = None

    def do_arm(self, arm: bool, force: bool, command: int, msg: Any) -> None:
        if arm:
            if self.armed:
                self.ack(command, MAV_RESULT_ACCEPTED, msg)
                return
            if self.mode not in self.ARMABLE and not force:
                self.event("Arm: Mode not armable", SEV_CRITICAL)
                self.ack(command, MAV_RESULT_FAILED, msg)
                return
            self.arm("GCS")
            self._climb_d = self.v.body.x[2]
            self.ack(command, MAV_RESULT_ACCEPTED, msg)
        else:
            if not self.armed:
                self.ack(command, MAV_RESULT_ACCEPTED, msg)
                return
            if not self.v.landed and not force:
                self.event("Disarm: vehicle is flying", SEV_CRITICAL)
                self.ack(command, MAV_RESULT_FAILED, msg)
                return
            self.disarm("GCS", None)
            self.ack(command, MAV_RESULT_ACCEPTED, msg)

    def do_takeoff(self, p: list[float], command: int, msg: Any) -> None:
        alt = p[6]
        if self.mode != "GUIDED" or not self.armed or not self.v.landed or not math.isfinite(alt) or alt <= 0:
            self.ack(command, MAV_RESULT_FAILED, msg)
            return
        x = self.v.body.x
        self.hold_sp = (x[0], x[1], self.v.ground_d_m - alt)
        self._guided_kind = "takeoff"
        self.ack(command, MAV_RESULT_ACCEPTED, msg)
        self.event(f"takeoff to {alt:.1f} m")

    def handle_attitude_target(self, msg: Any) -> None:
        if self.mode not in ("GUIDED", "GUIDED_NOGPS"):
            return                       # ArduPilot: silently ignored outside guided
        m = msg.type_mask
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        if m & TM_THROTTLE_IGNORE:
            self.rejected += 1
            return
        r = m & TM_RATES
        if r not in (0, TM_RATES):
            self.rejected += 1           # all three rates or none
            return
        if not _finite(msg.thrust) or (r == 0 and not _finite(*rates)):
            self.rejected += 1           # real ArduPilot raised an internal error here
            return
        q = tuple(msg.q)
        att_ignored = bool(m & TM_ATTITUDE_IGNORE)
        if not att_ignored:
            if not _finite(*q) or abs(math.sqrt(sum(a * a for a in q)) - 1.0) > 1e-3:
                self.rejected += 1
                return
        elif r == TM_RATES:
            self.rejected += 1
            return
        self.last_sp_t = self.t_s
        self._att_rates = (0.0, 0.0, 0.0) if r else rates
        self._att_q = None if att_ignored else q
        self._att_thrust = msg.thrust
        if self._guided_kind != "att":
            self._climb_d = self.v.body.x[2]
        self._guided_kind = "att"
        if self.armed:
            self._apply_att(0.0)

    def _apply_att(self, dt: float) -> None:
        v = self.v
        thr_direct = int(self.p("GUID_OPTIONS")) & 8
        th = max(0.0, min(1.0, self._att_thrust))
        if thr_direct:
            thrust = th
        else:
            # climb-rate request: 0.5 holds height, 1 -> WPNAV_SPEED_UP, 0 -> WPNAV_SPEED_DN
            if th >= 0.5:
                climb = (th - 0.5) * 2.0 * self.p("WPNAV_SPEED_UP") / 100.0
            else:
                climb = (th - 0.5) * 2.0 * self.p("WPNAV_SPEED_DN") / 100.0
            if v.landed and climb <= 0.0:
                thrust = 0.0
            else:
                thrust = self.pos.thrust_for_climb(max(dt, 0.01), -climb)
        if self._att_q is None:
            v.integrate_rates(self._att_rates, thrust)
        else:
            v.set_attitude(self._att_q, thrust, self._att_rates)

    def tick(self, dt: float) -> None:
        t = self.t_s
        self.update_wander(dt)
        v = self.v
        x = v.body.x
        if not self.armed:
            self.update_landed()
            return
        mode = self.mode
        if mode in ("GUIDED", "GUIDED_NOGPS"):
            kind = self._guided_kind
            if kind == "att":
                if t - self.last_sp_t > self.p("GUID_TIMEOUT"):
                    self._guided_kind = "level"
                    self._climb_d = x[2]
                    self.yaw_sp = _yaw_of(v.body.q_wxyz)
                    self.event("guided timeout: level, hold height")
                else:
                    self._apply_att(dt)
            if self._guided_kind == "level":
                self.pos.run(dt, (x[0], x[1], self._climb_d), self.yaw_sp, hold_xy=False)
            elif self._guided_kind == "takeoff":
                vz = -self.p("WPNAV_SPEED_UP") / 100.0 if x[2] > self.hold_sp[2] + 0.5 else None
                self.pos.run(dt, self.hold_sp, self.yaw_sp, vz_sp=vz)
                if abs(x[2] - self.hold_sp[2]) < 0.1:
                    self._guided_kind = "pos"
                    self.event("takeoff complete")
            elif self._guided_kind == "pos":
                if v.landed:
                    v.set_attitude(v.body.q_wxyz, 0.0)
                elif mode == "GUIDED":
                    self.pos.run(dt, self.hold_sp, self.yaw_sp)
                else:
                    self.pos.run(dt, self.hold_sp, self.yaw_sp, hold_xy=False)
        elif mode in ("LOITER", "POSHOLD", "BRAKE", "AUTO", "CIRCLE"):
            if v.landed:
                v.set_attitude(v.body.q_wxyz, 0.0)
            else:
                self.pos.run(dt, self.hold_sp, self.yaw_sp)
        elif mode in ("ALT_HOLD",):
            self.pos.run(dt, self.hold_sp, self.yaw_sp, hold_xy=False)
        elif mode in ("STABILIZE", "ACRO", "DRIFT", "SPORT", "THROW", "FLIP", "AUTOTUNE"):
            # sticks centred: level, mid throttle = the hover parameter (no height hold)
            if v.landed:
                v.set_attitude(v.body.q_wxyz, 0.0)
            else:
                v.set_attitude(_q_from_b3_yaw((0.0, 0.0, 1.0), self.yaw_sp), self.hover_param())
        elif mode in ("RTL", "SMART_RTL"):
            home = self.home_ned
            if not self._rtl_landing:
                sp = (x[0], x[1], self._rtl_alt_d) if x[2] > self._rtl_alt_d + 0.5 else \
                    (home[0], home[1], self._rtl_alt_d)
                self.pos.run(dt, sp, self.yaw_sp)
                if math.hypot(x[0] - home[0], x[1] - home[1]) < 0.5 and abs(x[2] - self._rtl_alt_d) < 0.5:
                    self._rtl_landing = True
            else:
                self._land(dt, (home[0], home[1]))
        elif mode == "LAND":
            self._land(dt, (self.hold_sp[0], self.hold_sp[1]))
        self.update_landed()
        if v.landed:
            if self.landed_since <= 0.0:
                self.landed_since = t
            if mode in ("LAND", "RTL", "SMART_RTL") and self.took_off and t - self.landed_since > 1.0:
                self.disarm("landed", SEV_INFO)
            elif self.p("DISARM_DELAY") > 0 and t - self.landed_since >= self.p("DISARM_DELAY") \
                    and not (self._guided_kind in ("takeoff", "att") and mode.startswith("GUIDED")
                             and t - self.last_sp_t < 0.5):
                self.disarm("auto disarm", SEV_INFO)
        else:
            self.landed_since = 0.0

    def _land(self, dt: float, xy: tuple[float, float]) -> None:
        x = self.v.body.x
        if self.v.landed:
            self.v.set_attitude(self.v.body.q_wxyz, 0.0)
            return
        hagl = self.v.ground_d_m - x[2]
        vz = self.p("LAND_SPEED") / 100.0 if hagl < 10.0 else 1.5
        self.pos.run(dt, (xy[0], xy[1], x[2]), self.yaw_sp, vz_sp=vz)


HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_AMSL_M = 47.397742, 8.545594, 488.0


def make_autopilot(name: str, vehicle: Vehicle, rng: Any, system_id: int = 1,
                   params: dict | None = None) -> AutopilotBase:
    """The emulated autopilot of flavour 'px4' or 'ardupilot'."""
    if name == "px4":
        return Px4Autopilot(vehicle, rng, system_id, params)
    if name == "ardupilot":
        return ArduPilotAutopilot(vehicle, rng, system_id, params)
    raise ValueError(f"unknown autopilot flavour {name!r}; choose 'px4' or 'ardupilot'")
