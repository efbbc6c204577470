"""The ArduPilot flavour: ArduCopter 4.7-dev as observed (guided attitude targets, GUID_OPTIONS,
GUID_TIMEOUT, mode numbers, its parameter table sent C-cast as REAL32 values, HEARTBEAT only
until streams are requested).

Sources: ../shared/AUTOPILOTS.md (ArduPilot sections) and the recordings in sitl/data/sysid/.
Frames: NED world, FRD body, SI units, radians.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.autopilot import AutopilotBase
from sitl.rc import pilot_climb_m_s, rc_channels
from sitl.ground_truth import GroundTruth
from sitl.ardupilot_params import ArduPilotParamCodec
from sitl import nogps
from sitl.params import ParamCodec
from sitl.position_control import ARDUPILOT_CASCADE, q_from_b3_yaw, yaw_of
from sitl.position_target import (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_LOCAL_NED,
                                  FRAME_LOCAL_OFFSET_NED)
from sitl.protocol import (LANDED_TAKEOFF, MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32,
                           MAV_PARAM_TYPE_REAL32, MAV_RESULT_ACCEPTED, MAV_RESULT_FAILED, SEV_CRITICAL,
                           SEV_INFO, SEV_WARNING, TM_ATTITUDE_IGNORE, TM_RATES, TM_THROTTLE_IGNORE,
                           finite)

PREARM_PERIOD_S = 30.0      # AP_Arming: failing pre-arm checks are reported every 30 s
# modes whose horizontal position controller runs (GCS_MAVLINK_Copter::base_mode: GUIDED_ENABLED)
POS_XY_MODES = ("GUIDED", "LOITER", "BRAKE", "AUTO", "RTL", "SMART_RTL", "LAND", "CIRCLE", "POSHOLD")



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
    LAND_MODE, RTL_MODE = "LAND", "RTL"
    UNKNOWN_MODE_RESULT = MAV_RESULT_FAILED
    LANDING_STATE_MODES = ("LAND",)
    DEFAULT_RATES_US = {"HEARTBEAT": 1_000_000}
    INTERVAL_P3_MUST_BE_ZERO = True
    CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
    SW_VERSION = (4 << 24) | (7 << 16) | (0 << 8) | 0
    STREAMS = AutopilotBase.STREAMS | {"SIM_STATE", "RAW_IMU", "SCALED_IMU", "EKF_STATUS_REPORT", "VFR_HUD",
                                       "AHRS2", "SCALED_PRESSURE"}
    CASCADE = ARDUPILOT_CASCADE
    TARGET_PER_AXIS_MASK = False    # all three position (velocity) bits ignore it, or none do
    TARGET_FRAMES = frozenset({FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED})
    BUMPLESS_Z = True               # AC_PosControl::init_z_controller keeps the throttle
    BOOT_POSITION_DELAY_S = 40.0    # EKF3 uses GPS ~40 s after SITL boot (AUTOPILOTS.md)
    # Mode::requires_GPS() in ArduCopter: these refuse to start (or arm) without a position
    NEEDS_POSITION = ("GUIDED", "LOITER", "AUTO", "RTL", "CIRCLE", "POSHOLD", "BRAKE", "SMART_RTL",
                      "DRIFT", "THROW")
    # climb rate from the throttle stick: with no RC it reads low (-> descend)
    PILOT_THROTTLE_MODES = ("LOITER", "POSHOLD", "ALT_HOLD")

    _guided_kind = "pos"             # pos | att | level | takeoff
    _att_rates = (0.0, 0.0, 0.0)
    _att_thrust = 0.5
    _att_q: tuple | None = None
    _prearm_next_t = 1.0
    _has_position = False

    def __init__(self, *args: Any, **kw: Any):
        super().__init__(*args, **kw)
        self._nogps_boot = nogps.NoGpsBoot()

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
            "MOT_HOVER_LEARN": (2, I8), "PILOT_SPEED_DN": (0, I16),
            "RCMAP_THROTTLE": (3, I8), "THR_DZ": (100, I16),
            **{f"RC{n}_{k}": (v, I16) for n in range(1, 5)
               for k, v in (("MIN", 1000), ("MAX", 2000), ("TRIM", 1500), ("DZ", 30 if n == 3 else 20))},
        }

    def param_codec(self) -> ParamCodec:
        return ArduPilotParamCodec()

    def hover_param(self) -> float:
        return self.p("MOT_THST_HOVER")

    def custom_mode(self) -> int:
        return self.MODES[self.mode]

    def base_mode(self) -> int:
        """GCS_MAVLINK_Copter::base_mode: custom, stabilize and manual input always; GUIDED_ENABLED
        while the horizontal position controller runs (not in GUIDED_NOGPS); never AUTO_ENABLED."""
        b = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED \
            | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.armed:
            b |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode in POS_XY_MODES and not (self.mode == "GUIDED" and self._guided_kind in ("att", "level")):
            b |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        return b

    def system_status(self) -> int:
        """ArduCopter: STANDBY until it flies (land_complete), ACTIVE in the air."""
        return mavlink.MAV_STATE_ACTIVE if self.armed and not self.v.landed else mavlink.MAV_STATE_STANDBY

    def rc_input(self) -> tuple[int, tuple[int, ...], int]:
        """The SITL always has RC input: its own (throttle low) or a pilot's (centred)."""
        return rc_channels(self.rc_present)

    def pilot_climb_m_s(self) -> float:
        """The climb rate (m/s, up) the throttle stick asks for (sitl.rc.pilot_climb_m_s)."""
        return pilot_climb_m_s(self.rc_input()[1], self.p)

    def mode_from_custom(self, main: int, sub: int) -> str | None:
        for name, num in self.MODES.items():
            if num == main:
                return name
        return None

    def mode_from_set_mode(self, custom_mode: int) -> str | None:
        return self.mode_from_custom(custom_mode & 0xFFFF, (custom_mode >> 24) & 0xFF)

    def request_mode(self, mode: str, command: int, msg: Any) -> None:
        if not self.ready.gps:
            why = nogps.mode_refusal(self, mode)
            if why is not None:
                self.event(why, SEV_WARNING)
                self.ack(command, MAV_RESULT_FAILED, msg)
                return
        elif mode in self.NEEDS_POSITION and not self.ready.position(self.t_s):
            self.statustext(SEV_WARNING, f"Mode change failed: {mode} requires position")
            self.events.append((round(self.t_s, 6), f"mode {mode} refused: no position"))
            self.ack(command, MAV_RESULT_FAILED, msg)
            return
        self.set_mode(mode, "commanded")
        self.ack(command, MAV_RESULT_ACCEPTED, msg)

    def prearm_failure(self) -> str | None:
        """The first failing pre-arm check for arming in the current mode (None: all pass)."""
        if not self.ready.gps:
            return nogps.prearm_failure(self)
        if not self.ready.prearm(self.t_s):
            return "PreArm: EKF3 waiting for GPS"
        if self.mode in self.NEEDS_POSITION and not self.ready.position(self.t_s):
            return "PreArm: Need Position Estimate"
        return None

    def update_boot(self) -> None:
        """Pre-arm failures every 30 s while disarmed; the EKF's GPS and origin texts when it
        gets a position (with GPS_GLOBAL_ORIGIN, as ArduPilot sends it when the origin is set)."""
        t = self.t_s
        if not self.ready.gps:
            self._nogps_boot.update(self)
        elif not self._has_position and self.ready.position(t):
            self._has_position = True
            self.statustext(SEV_INFO, "EKF3 IMU0 is using GPS")
            self.statustext(SEV_INFO, "EKF3 IMU0 origin set")
            self.event("position estimate ready")
            self.outbox.append(GroundTruth.gps_global_origin(int(round(t * 1e6))))
        if not self.armed and t >= self._prearm_next_t:
            self._prearm_next_t = t + PREARM_PERIOD_S
            why = self.prearm_failure()
            if why is not None:
                self.statustext(SEV_CRITICAL, why)

    def update_landed(self) -> None:
        """ArduCopter says TAKEOFF while its guided takeoff climbs (flightmode->is_taking_off())."""
        super().update_landed()
        if self._guided_kind == "takeoff" and self.mode == "GUIDED" and not self.v.landed:
            self.landed_state = LANDED_TAKEOFF

    def on_mode_entered(self, mode: str) -> None:
        self._guided_kind = "pos"
        self._climb_d = self.v.body.x[2]
        if mode in ("RTL", "SMART_RTL"):
            self.rtl.start()
        if mode in ("GUIDED", "GUIDED_NOGPS"):
            self.last_sp_t = -1e9

    # --- commands ------------------------------------------------------------------------------
    def do_arm(self, arm: bool, force: bool, command: int, msg: Any) -> None:
        if arm:
            if self.armed:
                self.ack(command, MAV_RESULT_ACCEPTED, msg)
                return
            if self.mode not in self.ARMABLE and not force:
                self.event("Arm: Mode not armable", SEV_CRITICAL)
                self.ack(command, MAV_RESULT_FAILED, msg)
                return
            why = None if force else self.prearm_failure()
            if why is not None:
                self.event(why, SEV_CRITICAL)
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
        if not finite(msg.thrust) or (r == 0 and not finite(*rates)):
            self.rejected += 1           # real ArduPilot raised an internal error here
            return
        q = tuple(msg.q)
        att_ignored = bool(m & TM_ATTITUDE_IGNORE)
        if not att_ignored:
            if not finite(*q) or abs(math.sqrt(sum(a * a for a in q)) - 1.0) > 1e-3:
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

    def accept_position_target(self, target: Any) -> None:
        """GUIDED only (elsewhere silently ignored, like attitude targets)."""
        if self.mode != "GUIDED":
            return
        self.target = target
        self.target_t = self.t_s
        if self._guided_kind != "target":
            self.pos.reset(keep_z=True)
        self._guided_kind = "target"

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

    # --- RTL / land parameters ----------------------------------------------------------------
    def rtl_altitude_d(self) -> float:
        """RTL_ALT (cm) above home, or where it is when higher."""
        return min(self.v.body.x[2], self.home_ned[2] - self.p("RTL_ALT") / 100.0)

    def land_speed_m_s(self, hagl_m: float) -> float:
        return self.p("LAND_SPEED") / 100.0 if hagl_m < 10.0 else 1.5

    # --- 100 Hz tick --------------------------------------------------------------------------
    def _fly_guided(self, dt: float, mode: str) -> None:
        v = self.v
        x = v.body.x
        if self._guided_kind == "att":
            if self.t_s - self.last_sp_t > self.p("GUID_TIMEOUT"):
                self._guided_kind = "level"
                self._climb_d = x[2]
                self.yaw_sp = yaw_of(v.body.q_wxyz)
                self.event("guided timeout: level, hold height")
            else:
                self._apply_att(dt)
        if self._guided_kind == "target":
            t = self.target
            if t is not None and t.velocity_only and self.t_s - self.target_t > self.p("GUID_TIMEOUT"):
                # ModeGuided: no velocity command for GUID_TIMEOUT -> stop (hold where it is)
                self._guided_kind = "pos"
                self.hold_sp = (x[0], x[1], x[2])
                self.yaw_sp = yaw_of(v.body.q_wxyz)
                self.event("guided velocity timeout: stop")
            elif v.landed and (t is None or t.pos_ned_m[2] is None or t.pos_ned_m[2] > x[2] - 0.1) \
                    and (t is None or t.vel_ned_m_s[2] is None or t.vel_ned_m_s[2] >= 0.0):
                self.idle_on_ground()
            else:
                self.fly_target(dt)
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
                self.idle_on_ground()
            elif mode == "GUIDED":
                self.pos.run(dt, self.hold_sp, self.yaw_sp)
            else:
                self.pos.run(dt, self.hold_sp, self.yaw_sp, hold_xy=False)

    def fly(self, dt: float) -> str:
        v = self.v
        mode = self.mode
        if mode in ("GUIDED", "GUIDED_NOGPS"):
            self._fly_guided(dt, mode)
        elif mode in self.PILOT_THROTTLE_MODES and self.pilot_climb_m_s() != 0.0:
            # the throttle stick out of its deadband (no pilot: the SITL's throttle at the
            # bottom -> -PILOT_SPEED_DN): climb or descend, and land
            climb = self.pilot_climb_m_s()
            if v.landed and climb <= 0.0:
                self.idle_on_ground()
            else:
                x = v.body.x
                self.pos.run(dt, (self.hold_sp[0], self.hold_sp[1], x[2]), self.yaw_sp,
                             vz_sp=-climb, hold_xy=mode != "ALT_HOLD")
        elif mode in ("LOITER", "POSHOLD", "BRAKE", "AUTO", "CIRCLE"):
            if v.landed:
                self.idle_on_ground()
            else:
                self.pos.run(dt, self.hold_sp, self.yaw_sp)
        elif mode in ("ALT_HOLD",):
            self.pos.run(dt, self.hold_sp, self.yaw_sp, hold_xy=False)
        elif mode in ("STABILIZE", "ACRO", "DRIFT", "SPORT", "THROW", "FLIP", "AUTOTUNE"):
            # sticks centred: level, mid throttle = the hover parameter (no height hold)
            if v.landed:
                self.idle_on_ground()
            else:
                v.set_attitude(q_from_b3_yaw((0.0, 0.0, 1.0), self.yaw_sp), self.hover_param())
        elif mode in ("RTL", "SMART_RTL"):
            self.rtl.tick(dt)
        elif mode == "LAND":
            self.rtl.land(dt, (self.hold_sp[0], self.hold_sp[1]))
        return mode

    def auto_disarm(self, mode: str) -> None:
        """Landed after LAND/RTL: disarm after 1 s; otherwise after DISARM_DELAY idle on the ground."""
        v, t = self.v, self.t_s
        if v.landed:
            if self.landed_since <= 0.0:
                self.landed_since = t
            if mode in ("LAND", "RTL", "SMART_RTL") and self.took_off and t - self.landed_since > 1.0:
                self.disarm("landed", SEV_INFO)
            elif self.p("DISARM_DELAY") > 0 and t - self.landed_since >= self.p("DISARM_DELAY") \
                    and not (self._guided_kind in ("takeoff", "att", "target") and mode.startswith("GUIDED")
                             and t - max(self.last_sp_t, self.target_t) < 0.5):
                self.disarm("auto disarm", SEV_INFO)
        else:
            self.landed_since = 0.0
