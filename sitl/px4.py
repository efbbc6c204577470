"""The PX4 flavour: PX4 1.18 as observed (commander mode rules, the offboard signal and its loss
failsafe to AUTO.RTL, the parameter table with INT32 sent bytewise, the onboard link's streams).

Sources: ../shared/AUTOPILOTS.md (PX4 sections) and the recordings in sitl/data/sysid/.
Frames: NED world, FRD body, SI units, radians.
"""

from __future__ import annotations

import math
import struct
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.autopilot import AutopilotBase
from sitl.geodesy import HOME_ALT_AMSL_M
from sitl.params import Param, ParamCodec
from sitl import nogps
from sitl.position_control import q_from_b3_yaw
from sitl.protocol import (MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32, MAV_RESULT_ACCEPTED,
                           MAV_RESULT_DENIED, MAV_RESULT_TEMPORARILY_REJECTED, SEV_CRITICAL, SEV_INFO,
                           TM_ATTITUDE_IGNORE, TM_RATES, TM_THROTTLE_IGNORE, finite)


class Px4ParamCodec(ParamCodec):
    """PX4's parameter protocol (src/modules/mavlink/mavlink_parameters.cpp): INT32 parameters
    travel bytewise (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE: the int32's bytes in the
    float field), FLOAT ones as REAL32; a PARAM_SET whose param_type is not the parameter's own
    (INT32 for PARAM_TYPE_INT32, REAL32 for PARAM_TYPE_FLOAT) is refused with PX4_ERR
    "param types mismatch param: NAME" and no PARAM_VALUE."""

    def refusal(self, p: Param, ptype: int) -> str | None:
        if ptype != p.ptype:
            return f"param types mismatch param: {p.name}"
        return None

    def encode(self, p: Param) -> float:
        if p.ptype == MAV_PARAM_TYPE_INT32:
            return struct.unpack("<f", struct.pack("<i", int(p.value)))[0]
        return p.value

    def decode(self, p: Param, value: float, ptype: int) -> float | None:
        if p.ptype == MAV_PARAM_TYPE_INT32:
            # memcpy of the float's bytes, as PX4 does: a plain float 1.0 becomes 1065353216
            try:
                return float(struct.unpack("<i", struct.pack("<f", value))[0])
            except (OverflowError, struct.error):
                return None
        return value


LAND_THR_MIN = 0.12   # PX4's MPC_THR_MIN default: the land detector's low-throttle reference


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
    LAND_MODE, RTL_MODE = "AUTO.LAND", "AUTO.RTL"
    UNKNOWN_MODE_RESULT = MAV_RESULT_DENIED
    TAKEOFF_STATE_MODES = ("AUTO.TAKEOFF",)
    LANDING_STATE_MODES = ("AUTO.LAND",)
    RTL_LANDING_STATE_MODES = ("AUTO.RTL",)
    RTL_LANDING_TEXT = "RTL: landing"
    # PX4 "onboard" MAVLink mode (the 14540 link): message -> interval (us)
    DEFAULT_RATES_US = {
        "HEARTBEAT": 1_000_000, "ATTITUDE": 10_000, "ATTITUDE_QUATERNION": 20_000,
        "HIGHRES_IMU": 20_000, "LOCAL_POSITION_NED": 33_333, "ODOMETRY": 33_333,
        "SYS_STATUS": 200_000, "EXTENDED_SYS_STATE": 200_000, "GLOBAL_POSITION_INT": 20_000,
        "HOME_POSITION": 2_000_000, "ESTIMATOR_STATUS": 1_000_000,
    }
    CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
    SW_VERSION = (1 << 24) | (18 << 16) | (0 << 8) | 255
    STREAMS = AutopilotBase.STREAMS | {"HIL_STATE_QUATERNION", "ESTIMATOR_STATUS"}
    BOOT_HEADING_DELAY_S = 3.0      # SIH: no heading at boot; the real flags were full <= 3.9 s after it
    FAKE_POSITION_WITHOUT_GPS = True   # LOCAL_POSITION_NED goes on without GPS (its height only an estimate)
    DEFAULT_RC_RATES_US = {"RC_CHANNELS": 200_000}
    # COM_OBL_RC_ACT: offboard-loss action when RC is present (src/modules/commander)
    OBL_RC_ACTION = {0: "POSCTL", 1: "ALTCTL", 2: "MANUAL", 3: "AUTO.RTL", 4: "AUTO.LAND", 5: "AUTO.LOITER"}

    # mavlink_receiver: LOCAL_NED, or BODY_NED velocities rotated by the heading
    TARGET_FRAMES = frozenset({1, 8})
    TARGET_BODY_POSITIONS = False
    TARGET_FRAME_REFUSAL = "SET_POSITION_TARGET_LOCAL_NED coordinate frame {} unsupported"
    _last_thrust = 0.0
    _of_kind = "att"                 # what the newest offboard setpoint was: att | target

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

    def param_codec(self) -> ParamCodec:
        return Px4ParamCodec()

    def hover_param(self) -> float:
        return self.p("MPC_THR_HOVER")

    def custom_mode(self) -> int:
        main, sub = self.MODES[self.mode]
        return (sub << 24) | (main << 16)

    def base_mode(self) -> int:
        b = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            b |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode == "OFFBOARD":
            return b   # PX4 1.18 SIH in OFFBOARD: custom (and armed) only
        if self.mode not in ("MANUAL", "ACRO", "STABILIZED"):
            b |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.mode.startswith("AUTO"):
            b |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        return b

    def mode_from_custom(self, main: int, sub: int) -> str | None:
        """PX4 main mode (and AUTO sub mode; AUTO with sub 0 means AUTO.LOITER)."""
        for name, (m, s) in self.MODES.items():
            if m == main and (m != 4 or s == sub):
                return name
        if main == 4 and sub == 0:
            return "AUTO.LOITER"
        return None

    def mode_from_set_mode(self, custom_mode: int) -> str | None:
        return self.mode_from_custom((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)

    def offboard_available(self) -> bool:
        """Setpoints streamed with gaps < 0.5 s (> 2 Hz) for >= 1 s and not timed out."""
        t = self.t_s
        return (t - self.last_sp_t) <= self.p("COM_OF_LOSS_T") and t - self.stream_start_t >= 1.0

    # --- commands --------------------------------------------------------------------------
    def request_mode(self, mode: str, command: int, msg: Any) -> None:
        why = None if self.ready.gps else nogps.px4_mode_refusal(self, mode)
        if why is not None:
            self.event(why, SEV_CRITICAL)
            self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
            return
        if not self.ready.gps and mode == "AUTO.LAND" and self.armed and self.mode != mode:
            self.statustext(SEV_CRITICAL, nogps.PX4_DESCEND_TEXT)   # Descend, shown as Land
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
            why = None if self.ready.gps else nogps.px4_arm_refusal(self)
            if why is not None:
                self.event(why, SEV_CRITICAL)
                self.ack(command, MAV_RESULT_TEMPORARILY_REJECTED, msg)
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
            self.statustext(SEV_INFO, "Armed by external command")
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
        self.statustext(SEV_INFO, f"Using minimum takeoff altitude: {h:.2f} m")

    def handle_attitude_target(self, msg: Any) -> None:
        m = msg.type_mask
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        if not finite(msg.thrust, *rates):
            self.rejected += 1
            return
        att_ignored = bool(m & TM_ATTITUDE_IGNORE)
        q = tuple(msg.q)
        if not att_ignored:
            if not finite(*q) or abs(math.sqrt(sum(a * a for a in q)) - 1.0) > 1e-2:
                self.rejected += 1
                return
        elif (m & TM_RATES) == TM_RATES:
            self.rejected += 1          # nothing to follow
            return
        t = self.t_s
        if t - self.last_sp_t > 0.5:
            self.stream_start_t = t
        self.last_sp_t = t
        self._of_kind = "att"
        thrust = self._last_thrust if m & TM_THROTTLE_IGNORE else min(1.0, max(0.0, msg.thrust))
        self._last_thrust = thrust
        if self.mode != "OFFBOARD" or not self.armed:
            return
        r = tuple(0.0 if m & (1 << i) else rates[i] for i in range(3))
        if att_ignored:
            self.v.set_rates(r, thrust)
        else:
            self.v.set_attitude(q, thrust, r)

    def accept_position_target(self, target: Any) -> None:
        """Position / velocity setpoints feed the same offboard signal as attitude ones; in
        OFFBOARD the newest setpoint's kind decides what flies (offboard_control_mode)."""
        t = self.t_s
        if t - self.last_sp_t > 0.5:
            self.stream_start_t = t
        self.last_sp_t = t
        self.target = target
        self.target_t = t
        self._of_kind = "target"

    def on_mode_entered(self, mode: str) -> None:
        if mode == "AUTO.RTL":
            self.rtl.start()

    # --- RTL / land parameters ----------------------------------------------------------------
    def rtl_altitude_d(self) -> float:
        """Return altitude: at least RTL_RETURN_ALT capped by the RTL_CONE_ANG cone; never lower."""
        x = self.v.body.x
        d = math.hypot(x[0] - self.home_ned[0], x[1] - self.home_ned[1])
        cone = math.radians(max(1.0, min(89.0, self.p("RTL_CONE_ANG"))))
        need = min(self.p("RTL_RETURN_ALT"), d / math.tan(cone))
        alt = max(self.home_ned[2] - x[2], need)
        return self.home_ned[2] - alt

    def land_speed_m_s(self, hagl_m: float) -> float:
        s = self.p("MPC_LAND_SPEED")
        return s if hagl_m < 10.0 else 1.5 * s

    # --- 100 Hz tick --------------------------------------------------------------------------
    def fly(self, dt: float) -> str:
        x = self.v.body.x
        v = self.v
        if self.mode == "OFFBOARD" and self.t_s - self.last_sp_t > self.p("COM_OF_LOSS_T"):
            self.event("No offboard signal", SEV_CRITICAL)
            if self.rc_present:
                target = self.OBL_RC_ACTION.get(int(self.p("COM_OBL_RC_ACT")), "POSCTL")
                self.set_mode(target, "failsafe: offboard signal lost")
            elif not self.ready.gps:
                # RTL and Land need a position: the failsafe falls back to Descend, which
                # PX4's HEARTBEAT shows as AUTO.LAND
                self.set_mode("AUTO.LAND", "failsafe: offboard signal lost, descend")
                self.statustext(SEV_CRITICAL, nogps.PX4_DESCEND_TEXT)
            else:
                # with no RC connected PX4 goes to RTL (COM_OBL_RC_ACT applies only with RC)
                self.set_mode("AUTO.RTL", "failsafe: offboard signal lost")
                self.statustext(SEV_CRITICAL, "Failsafe activated: Autopilot disengaged, switching to RTL")
        mode = self.mode
        if mode == "OFFBOARD" and self._of_kind == "target":
            self.fly_target(dt)
        elif mode == "AUTO.TAKEOFF":
            vz = -self.p("MPC_TKO_SPEED") if x[2] > self.hold_sp[2] + 0.3 else None
            self.pos.run(dt, self.hold_sp, self.yaw_sp, vz_sp=vz)
            if abs(x[2] - self.hold_sp[2]) < 0.15:
                self.event("takeoff complete")
                sp = self.hold_sp
                self.set_mode("AUTO.LOITER", "takeoff complete")
                self.hold_sp = sp
        elif mode in ("AUTO.LOITER", "POSCTL", "AUTO.MISSION", "AUTO.READY"):
            if v.landed and self.hold_sp[2] >= v.ground_d_m - 0.05:
                self.idle_on_ground()
            else:
                self.pos.run(dt, self.hold_sp, self.yaw_sp)
        elif mode in ("ALTCTL", "STABILIZED", "MANUAL", "ACRO"):
            # sticks centred: level; ALTCTL holds height, the others hold the hover parameter
            if mode == "ALTCTL":
                self.pos.run(dt, self.hold_sp, self.yaw_sp, hold_xy=False)
            else:
                v.set_attitude(q_from_b3_yaw((0.0, 0.0, 1.0), self.yaw_sp), self.hover_param())
        elif mode == "AUTO.RTL":
            self.rtl.tick(dt)
        elif mode == "AUTO.LAND":
            self.rtl.land(dt, (self.hold_sp[0], self.hold_sp[1]))
        return mode

    def auto_disarm(self, mode: str) -> None:
        """Landed for COM_DISARM_LAND, or never took off within COM_DISARM_PRFLT. Landed as
        PX4's land detector has it: on the ground with the throttle at most 10 % of the way
        from MPC_THR_MIN to hover (its maybe-landed rule), not merely resting under a thrust
        below the weight (a client's rate stream pressing the vehicle down is still flying)."""
        v, t = self.v, self.t_s
        low = v.thrust_sp <= LAND_THR_MIN + 0.1 * (self.hover_param() - LAND_THR_MIN)
        if v.landed and low:
            if self.landed_since <= 0.0:
                self.landed_since = t
            limit = self.p("COM_DISARM_LAND") if self.took_off else self.p("COM_DISARM_PRFLT")
            if limit > 0 and t - self.landed_since >= limit and mode != "AUTO.TAKEOFF":
                if self.took_off:
                    self.event("Landing detected", SEV_INFO)
                self.disarm("landing" if self.took_off else "auto preflight disarming")
        else:
            self.landed_since = 0.0
