"""PX4 and ArduPilot over raw MAVLink (pymavlink's generated codec), on any Transport.

We are an onboard component (MAV_TYPE_ONBOARD_CONTROLLER, component 191) and speak MAVLink 2.
The link is non-blocking and clock-agnostic (see base.py). What each autopilot needs
(AUTOPILOTS.md):
  PX4: SET_ATTITUDE_TARGET type_mask 128 (rates only), thrust normalised 0..1; modes through
       DO_SET_MODE with custom main/sub mode; hover thrust MPC_THR_HOVER; takeoff height
       MIS_TAKEOFF_ALT then NAV_TAKEOFF with NaN position/altitude.
  ArduCopter: setpoints only act in GUIDED / GUIDED_NOGPS; all three rate bits set together
       (mask 128); thrust means throttle only with GUID_OPTIONS bit 3 (checked, set if clear);
       SET_MESSAGE_INTERVAL needs p3 = 0; hover thrust MOT_THST_HOVER; NAV_TAKEOFF p7 = height.
Per-tick methods never raise: bad bytes and bad samples are counted and dropped.
"""

from __future__ import annotations

import math
import select
import time
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link.base import (RESULT_ACCEPTED, RESULT_IN_PROGRESS, RESULT_TIMEOUT, LinkStats,
                                Pending, VehicleInfo)
from offboard.link.transport import Transport
from offboard.safety.watchdog import observation_problem
from offboard.types import Command, Observation

OUR_COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_STATE_ACTIVE = 4
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
CMD_NAV_TAKEOFF = 22
CMD_SET_MESSAGE_INTERVAL = 511

TYPE_MASK_RATES_ONLY = 128  # ATTITUDE_IGNORE: body rates + thrust

# PX4 custom mode: main mode in bits 16..23, sub mode in 24..31
PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
            7: "STABILIZED", 8: "RATTITUDE"}
PX4_AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
                8: "FOLLOW_TARGET", 9: "PRECLAND"}
PX4_GENERIC = {"offboard": (6, 0), "hold": (4, 3), "takeoff": (4, 3), "land": (4, 6), "rtl": (4, 5)}
PX4_GENERIC_NAMES = {"offboard": {"OFFBOARD"}, "hold": {"AUTO.LOITER"}, "takeoff": {"AUTO.LOITER", "AUTO.TAKEOFF"},
                     "land": {"AUTO.LAND"}, "rtl": {"AUTO.RTL"}}

AP_COPTER_MODES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
                   6: "RTL", 7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP",
                   15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB",
                   20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
                   25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL"}
AP_GENERIC = {"offboard": 20, "hold": 5, "takeoff": 4, "land": 9, "rtl": 6}
AP_GENERIC_NAMES = {"offboard": {"GUIDED_NOGPS"}, "hold": {"LOITER"}, "takeoff": {"GUIDED"},
                    "land": {"LAND"}, "rtl": {"RTL"}}

HOVER_PARAM = {"px4": "MPC_THR_HOVER", "ardupilot": "MOT_THST_HOVER"}
GUID_OPTIONS_THRUST_BIT = 8  # bit 3: SET_ATTITUDE_TARGET thrust is throttle, not climb rate


def offboard_param_checks(autopilot: str, loss_timeout_s: float) -> dict:
    """What prepare_offboard needs of each parameter: name -> (is_ok(value), fixed(value)).

    Both: the offboard-loss timeout (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT) at most
    loss_timeout_s; ArduPilot: GUID_OPTIONS bit 3 (thrust is throttle). Shared by both links."""
    lim = loss_timeout_s
    if autopilot == "px4":
        return {"COM_OF_LOSS_T": (lambda v: 0.0 < v <= lim + 1e-6, lambda v: lim)}
    return {"GUID_OPTIONS": (lambda v: bool(int(v) & GUID_OPTIONS_THRUST_BIT),
                             lambda v: float(int(v) | GUID_OPTIONS_THRUST_BIT)),
            "GUID_TIMEOUT": (lambda v: 0.0 < v <= lim + 1e-6, lambda v: lim)}

# telemetry we ask for, and at what fraction of the setpoint rate
ATT_QUAT_ID = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
LOCAL_POS_ID = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ATTITUDE_ID = mavlink.MAVLINK_MSG_ID_ATTITUDE
EXT_SYS_STATE_ID = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE


def px4_mode_name(custom_mode: int) -> str:
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    name = PX4_MAIN.get(main, f"MAIN{main}")
    if main == 4:
        name += "." + PX4_AUTO_SUB.get(sub, f"SUB{sub}")
    return name


def euler_to_quat(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """ZYX Euler angles (rad) -> (w, x, y, z), body FRD -> NED."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


class PymavlinkLink:
    """VehicleLink over a byte Transport.

    vel_max_age_s: an attitude sample is paired with the newest LOCAL_POSITION_NED only if
    their autopilot time stamps differ by less than this; otherwise no observation is made
    (the telemetry watchdog then fires, as it should when velocity stops).
    offboard_loss_timeout_s: what prepare_offboard sets COM_OF_LOSS_T / GUID_TIMEOUT to (s).
    heartbeat_hz: HEARTBEAT rate requested with the telemetry (mode changes seen sooner).
    on_rx / on_tx: optional callbacks (now_s, raw bytes) for the flight recorder.
    """

    def __init__(self, transport: Transport, *, system_id: int = 1, component_id: int = OUR_COMPONENT_ID,
                 vel_max_age_s: float = 0.3, autopilot: str | None = None,
                 offboard_loss_timeout_s: float = 0.5, heartbeat_hz: float = 10.0,
                 on_rx: Callable[[float, bytes], None] | None = None,
                 on_tx: Callable[[float, bytes], None] | None = None):
        self.transport = transport
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.info: VehicleInfo | None = None
        self.stats = LinkStats()
        self.vel_max_age_s = vel_max_age_s
        self.heartbeat_hz = heartbeat_hz
        self._force_autopilot = autopilot
        self.on_rx, self.on_tx = on_rx, on_tx
        self.params: dict[str, float] = {}
        self.statustext: list[tuple[float, int, str]] = []
        self._pending_cmd: dict[int, Pending] = {}
        self._pending_param: dict[str, tuple[Pending, float]] = {}
        self._prep: tuple[Pending, dict, dict] | None = None
        self._prep_retry_s = -1e9
        self.offboard_loss_timeout_s = offboard_loss_timeout_s
        self._custom_mode: int | None = None
        self._base_mode = 0
        self._mode_name: str | None = None
        self._last_rx_s: float | None = None
        self._last_hb_s: float | None = None
        self._last_hb_sent_s: float | None = None
        self._t0_s: float | None = None
        self._vel: tuple[float, tuple[float, float, float], tuple[float, float, float]] | None = None
        self._last_quat_t: float | None = None
        self._last_sample_t: float | None = None
        self._landed_state: int | None = None
        self._rate_window: dict[int, list[float]] = {}
        self._rates_hz: dict[int, float] = {}
        self._rate_check_s: float | None = None
        self._now_s = 0.0
        self.last_drop_reason = ""
        self.changed_params: dict[str, float] = {}  # name -> value before prepare_offboard

    # ---------------------------------------------------------------- state views
    @property
    def mode_name(self) -> str | None:
        return self._mode_name

    @property
    def armed(self) -> bool:
        return bool(self._base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def last_rx_s(self) -> float | None:
        return self._last_rx_s

    @property
    def last_heartbeat_s(self) -> float | None:
        return self._last_hb_s

    @property
    def landed(self) -> bool | None:
        """From EXTENDED_SYS_STATE (1 = on ground), None when not streamed."""
        return None if self._landed_state is None else self._landed_state == 1

    @property
    def pos_ned_m(self) -> tuple[float, float, float] | None:
        return self._vel[2] if self._vel is not None else None

    @property
    def hover_thrust_norm(self) -> float | None:
        if self.info is None:
            return None
        v = self.params.get(HOVER_PARAM[self.info.autopilot])
        return v if v is not None and math.isfinite(v) and 0.05 <= v <= 0.95 else None

    def rate_hz(self, msg_id: int) -> float:
        """Measured arrival rate of a message id over the last ~1 s window (Hz)."""
        return self._rates_hz.get(msg_id, 0.0)

    def mode_is(self, generic: str) -> bool:
        if self.info is None or self._mode_name is None:
            return False
        names = (PX4_GENERIC_NAMES if self.info.autopilot == "px4" else AP_GENERIC_NAMES).get(generic, set())
        return self._mode_name in names

    # ---------------------------------------------------------------- output
    def _send(self, msg) -> None:
        try:
            buf = msg.pack(self.mav)
            self.mav.seq = (self.mav.seq + 1) % 256
        except Exception:  # noqa: BLE001 - e.g. a value out of a field's range: never raise per tick
            self.stats.setpoints_refused += 1
            return
        self.transport.write(buf)
        if self.on_tx is not None:
            try:
                self.on_tx(self._now_s, buf)
            except Exception:  # noqa: BLE001
                pass

    def _boot_ms(self, now_s: float) -> int:
        if self._t0_s is None:
            self._t0_s = now_s
        return int((now_s - self._t0_s) * 1000.0) & 0xFFFFFFFF

    def send_heartbeat(self, now_s: float) -> None:
        self._last_hb_sent_s = now_s
        self._send(self.mav.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                             MAV_STATE_ACTIVE))

    def send_setpoint(self, cmd: Command, now_s: float) -> bool:
        """SET_ATTITUDE_TARGET, body rates (rad/s FRD) + normalised thrust, type_mask 128.
        The quaternion is ignored (mask) but sent unit because ArduPilot validates it."""
        self._now_s = now_s
        wx, wy, wz = cmd.rate_frd_rad_s
        th = cmd.thrust_norm
        if not all(isinstance(x, (int, float)) and math.isfinite(x) for x in (wx, wy, wz, th)) or not 0.0 <= th <= 1.0:
            self.stats.setpoints_refused += 1
            return False
        ts, tc = self._target()
        self._send(self.mav.set_attitude_target_encode(self._boot_ms(now_s), ts, tc, TYPE_MASK_RATES_ONLY,
                                                       (1.0, 0.0, 0.0, 0.0), float(wx), float(wy), float(wz), float(th)))
        self.stats.setpoints_sent += 1
        return True

    def _target(self) -> tuple[int, int]:
        return (self.info.system_id, self.info.component_id) if self.info else (1, 1)

    def command_long(self, command: int, params: tuple[float, ...], now_s: float, what: str,
                     timeout_s: float = 1.5) -> Pending:
        """COMMAND_LONG; the returned Pending is resolved by the matching COMMAND_ACK."""
        self._now_s = now_s
        p = list(params) + [0.0] * (7 - len(params))
        ts, tc = self._target()
        self._send(self.mav.command_long_encode(ts, tc, command, 0, *[float(x) for x in p]))
        pend = Pending(what, now_s, timeout_s)
        old = self._pending_cmd.get(command)
        if old is not None and not old.done:
            old.result, old.message = RESULT_TIMEOUT, "superseded"
        self._pending_cmd[command] = pend
        return pend

    def set_mode(self, generic: str, now_s: float) -> Pending:
        if self.info is None:
            return Pending(f"mode {generic}", now_s, 0.0, RESULT_TIMEOUT, "no vehicle identified")
        if self.info.autopilot == "px4":
            main, sub = PX4_GENERIC[generic]
            return self.command_long(CMD_DO_SET_MODE, (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub), now_s,
                                     f"mode {generic} (PX4 {px4_mode_name((main << 16) | (sub << 24))})")
        num = AP_GENERIC[generic]
        return self.command_long(CMD_DO_SET_MODE, (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, num), now_s,
                                 f"mode {generic} (ArduPilot {AP_COPTER_MODES[num]})")

    def arm(self, arm: bool, now_s: float) -> Pending:
        return self.command_long(CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0,), now_s,
                                 "arm" if arm else "disarm")

    def takeoff(self, alt_m: float, now_s: float) -> Pending:
        """The autopilot's own takeoff to alt_m above home (call in the 'takeoff' mode, armed)."""
        nan = float("nan")
        if self.info is not None and self.info.autopilot == "px4":
            # PX4 climbs to MIS_TAKEOFF_ALT when the altitude is NaN
            self.set_param("MIS_TAKEOFF_ALT", alt_m, now_s)
            return self.command_long(CMD_NAV_TAKEOFF, (nan, 0.0, 0.0, nan, nan, nan, nan), now_s,
                                     f"takeoff to {alt_m:g} m")
        return self.command_long(CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt_m), now_s,
                                 f"takeoff to {alt_m:g} m")

    def request_param(self, name: str, now_s: float) -> None:
        ts, tc = self._target()
        self._now_s = now_s
        self._send(self.mav.param_request_read_encode(ts, tc, name.encode(), -1))

    def set_param(self, name: str, value: float, now_s: float, timeout_s: float = 1.5) -> Pending:
        """PARAM_SET; resolved ACCEPTED when PARAM_VALUE echoes the new value."""
        ts, tc = self._target()
        self._now_s = now_s
        is_int = self.info is not None and self.info.autopilot == "px4" and float(value).is_integer() and name != "MIS_TAKEOFF_ALT"
        ptype = mavlink.MAV_PARAM_TYPE_INT32 if is_int else mavlink.MAV_PARAM_TYPE_REAL32
        self._send(self.mav.param_set_encode(ts, tc, name.encode(), float(value), ptype))
        pend = Pending(f"set {name}={value:g}", now_s, timeout_s)
        self._pending_param[name] = (pend, float(value))
        return pend

    def request_telemetry(self, rate_hz: float, now_s: float) -> None:
        """SET_MESSAGE_INTERVAL for what an observation needs (p3 = 0: ArduPilot denies others)."""
        # HEARTBEAT faster than its 1 Hz default: a pilot's mode switch is seen within 0.1 s
        for msg_id, hz in ((ATT_QUAT_ID, rate_hz), (LOCAL_POS_ID, min(rate_hz, 50.0)), (EXT_SYS_STATE_ID, 5.0),
                           (mavlink.MAVLINK_MSG_ID_HEARTBEAT, self.heartbeat_hz)):
            self.command_long(CMD_SET_MESSAGE_INTERVAL, (msg_id, 1e6 / hz, 0.0), now_s,
                              f"interval {msg_id} {hz:g} Hz")

    def prepare_offboard(self, now_s: float) -> Pending:
        """Make the autopilot ready for rate setpoints; ACCEPTED once every parameter is right.

        ArduPilot: GUID_OPTIONS bit 3 (thrust is throttle, not a climb rate). Both: the
        offboard-loss timeout (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT) is cut to
        offboard_loss_timeout_s, because until it expires the autopilot keeps flying our last
        body RATES: at 1 rad/s the default 1 s (PX4) / 3 s (ArduPilot) is a flip."""
        if self.info is None:
            return Pending("prepare offboard", now_s, 0.0, RESULT_TIMEOUT, "no vehicle identified")
        checks = offboard_param_checks(self.info.autopilot, self.offboard_loss_timeout_s)
        pend = Pending("prepare offboard (" + ", ".join(checks) + ")", now_s, 4.0)
        self._prep = (pend, checks, {})
        for name in checks:
            self._prep_check(name, now_s)
        return pend

    def _prep_check(self, name: str, now_s: float) -> None:
        """Advance the prepare_offboard state for one parameter: read, fix, or mark good."""
        if self._prep is None:
            return
        pend, checks, good = self._prep
        if pend.done or name not in checks:
            return
        v = self.params.get(name)
        if v is None:
            self.request_param(name, now_s)
        elif checks[name][0](v):
            good[name] = v
        else:
            entry = self._pending_param.get(name)
            if entry is None or entry[0].done:
                self.changed_params.setdefault(name, v)  # the user's value, restored at the end
                self.set_param(name, checks[name][1](v), now_s)
        if len(good) == len(checks):
            pend.result = RESULT_ACCEPTED
            pend.message = ", ".join(f"{k}={v:g}" for k, v in good.items())

    def restore_params(self, now_s: float) -> list[str]:
        """Set back what prepare_offboard changed (see VehicleLink.restore_params)."""
        names = []
        try:
            for name, value in list(self.changed_params.items()):
                self.set_param(name, value, now_s)
                names.append(name)
            self.changed_params.clear()
        except Exception:  # noqa: BLE001 - called on the way out, must not raise
            pass
        return names

    # ---------------------------------------------------------------- periodic
    def service(self, now_s: float) -> None:
        """Heartbeat at 1 Hz, request timeouts, rate measurement. Never raises."""
        self._now_s = now_s
        try:
            if self._last_hb_sent_s is None or now_s - self._last_hb_sent_s >= 1.0:
                self.send_heartbeat(now_s)
            for pend in list(self._pending_cmd.values()):
                if not pend.done and now_s - pend.sent_s > pend.timeout_s:
                    pend.result, pend.message = RESULT_TIMEOUT, "no COMMAND_ACK"
            for name, (pend, _) in list(self._pending_param.items()):
                if not pend.done and now_s - pend.sent_s > pend.timeout_s:
                    pend.result, pend.message = RESULT_TIMEOUT, "no PARAM_VALUE echo"
            if self._prep is not None and not self._prep[0].done:
                pend, checks, good = self._prep
                if now_s - pend.sent_s > pend.timeout_s:
                    missing = [k for k in checks if k not in good]
                    pend.result, pend.message = RESULT_TIMEOUT, "not confirmed: " + ", ".join(missing)
                elif now_s - self._prep_retry_s >= 0.5:
                    self._prep_retry_s = now_s
                    for k in checks:
                        if k not in good:
                            self._prep_check(k, now_s)
            if self._rate_check_s is None:
                self._rate_check_s = now_s
            elif now_s - self._rate_check_s >= 1.0:
                span = now_s - self._rate_check_s
                self._rates_hz = {k: len(v) / span for k, v in self._rate_window.items()}
                self._rate_window = {k: [] for k in self._rate_window}
                self._rate_check_s = now_s
        except Exception:  # noqa: BLE001 - per-tick
            pass

    # ---------------------------------------------------------------- input
    def poll(self, now_s: float) -> list[Observation]:
        """Parse all pending bytes. Returns the new valid observations, oldest first."""
        self._now_s = now_s
        data = self.transport.read()
        if not data:
            return []
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - robust_parsing should prevent this; count anyway
            self.stats.rx_bad += 1
            self.mav.buf = bytearray()
            self.mav.buf_index = 0
            return []
        out: list[Observation] = []
        rec = self.on_rx
        for m in msgs:
            if rec is not None:
                # one packet per call: a .tlog holds whole packets, one timestamp each
                try:
                    if m.get_msgId() >= 0:
                        rec(now_s, bytes(m.get_msgbuf()))
                except Exception:  # noqa: BLE001
                    pass
            try:
                obs = self._handle(m, now_s)
            except Exception:  # noqa: BLE001 - a malformed field must not stop the loop
                self.stats.rx_bad += 1
                continue
            if obs is not None:
                out.append(obs)
        return out

    def _handle(self, m, now_s: float) -> Observation | None:
        mid = m.get_msgId()
        if mid < 0:  # MAVLink_bad_data
            self.stats.rx_bad += 1
            return None
        src_sys = m.get_srcSystem()
        if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return self._on_heartbeat(m, now_s)
        if self.info is None or src_sys != self.info.system_id:
            return None  # someone else on the link (a GCS, another vehicle)
        self._last_rx_s = now_s
        self.stats.rx_messages += 1
        t = m.get_type()
        self.stats.by_type[t] = self.stats.by_type.get(t, 0) + 1
        self._rate_window.setdefault(mid, []).append(now_s)
        if mid == ATT_QUAT_ID:
            self._last_quat_t = m.time_boot_ms * 1e-3
            return self._sample(m.time_boot_ms * 1e-3, (m.q1, m.q2, m.q3, m.q4),
                                (m.rollspeed, m.pitchspeed, m.yawspeed))
        if mid == ATTITUDE_ID:
            t_s = m.time_boot_ms * 1e-3
            if self._last_quat_t is not None and abs(t_s - self._last_quat_t) < 0.5:
                return None  # ATTITUDE_QUATERNION is streaming: use it, not Euler angles
            return self._sample(t_s, euler_to_quat(m.roll, m.pitch, m.yaw), (m.rollspeed, m.pitchspeed, m.yawspeed))
        if mid == LOCAL_POS_ID:
            vals = (m.vx, m.vy, m.vz, m.x, m.y, m.z)
            if all(math.isfinite(v) for v in vals):
                self._vel = (m.time_boot_ms * 1e-3, (m.vx, m.vy, m.vz), (m.x, m.y, m.z))
            else:
                self.stats.samples_dropped += 1
            return None
        if mid == mavlink.MAVLINK_MSG_ID_COMMAND_ACK:
            pend = self._pending_cmd.get(m.command)
            if pend is not None and not pend.done and m.result != RESULT_IN_PROGRESS:
                pend.result = m.result
            return None
        if mid == mavlink.MAVLINK_MSG_ID_PARAM_VALUE:
            self._on_param(m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace"),
                           float(m.param_value), now_s)
            return None
        if mid == EXT_SYS_STATE_ID:
            self._landed_state = m.landed_state
            return None
        if mid == mavlink.MAVLINK_MSG_ID_STATUSTEXT:
            text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
            self.statustext.append((now_s, m.severity, text.rstrip("\x00")))
            del self.statustext[:-50]
        return None

    def _on_heartbeat(self, m, now_s: float) -> None:
        if m.autopilot in (MAV_AUTOPILOT_INVALID,) or m.type in (6, MAV_TYPE_ONBOARD_CONTROLLER, 26, 27):
            return None  # a GCS, a companion, a camera...: not the vehicle
        src_sys, src_comp = m.get_srcSystem(), m.get_srcComponent()
        if self.info is None:
            if self._force_autopilot is not None:
                ap = self._force_autopilot
            elif m.autopilot == MAV_AUTOPILOT_PX4:
                ap = "px4"
            elif m.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
                ap = "ardupilot"
            else:
                return None  # an autopilot we do not know how to fly
            self.info = VehicleInfo(ap, src_sys, src_comp, m.type)
            # ask once for what we need to know; repeated later by the runtime if missing
            self.request_param(HOVER_PARAM[ap], now_s)
            if ap == "ardupilot":
                self.request_param("GUID_OPTIONS", now_s)
        elif src_sys != self.info.system_id or src_comp != self.info.component_id:
            return None
        self._last_rx_s = now_s
        self._last_hb_s = now_s
        self.stats.rx_messages += 1
        self.stats.by_type["HEARTBEAT"] = self.stats.by_type.get("HEARTBEAT", 0) + 1
        self._base_mode = m.base_mode
        self._custom_mode = m.custom_mode
        if self.info.autopilot == "px4":
            self._mode_name = px4_mode_name(m.custom_mode)
        else:
            self._mode_name = AP_COPTER_MODES.get(m.custom_mode, f"MODE{m.custom_mode}")
        return None

    def _on_param(self, name: str, value: float, now_s: float) -> None:
        name = name.rstrip("\x00")
        self.params[name] = value
        entry = self._pending_param.get(name)
        if entry is not None and not entry[0].done and abs(entry[1] - value) <= 1e-4 * max(1.0, abs(value)):
            entry[0].result = RESULT_ACCEPTED
        if self._prep is not None and name in self._prep[1]:
            self._prep_check(name, now_s)

    def _sample(self, t_s: float, q, rates) -> Observation | None:
        v = self._vel
        if v is None or abs(t_s - v[0]) > self.vel_max_age_s:
            return None
        if self._last_sample_t is not None and t_s <= self._last_sample_t and t_s > self._last_sample_t - 5.0:
            return None  # duplicate or reordered; a jump back by > 5 s is a reboot: accept
        obs = Observation(t_s, (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
                          (float(rates[0]), float(rates[1]), float(rates[2])), v[1], pos_ned_m=v[2])
        problem = observation_problem(obs)
        if problem is not None:
            self.stats.samples_dropped += 1
            self.last_drop_reason = problem
            return None
        self._last_sample_t = t_s
        self.stats.samples += 1
        return obs

    def wait_readable(self, timeout_s: float) -> None:
        """Block up to timeout_s for input (select on the socket); the real-time driver's sleep."""
        fd = self.transport.fileno()
        if fd is None:
            time.sleep(min(max(timeout_s, 0.0), 0.001))
            return
        try:
            select.select([fd], [], [], max(timeout_s, 0.0))
        except (OSError, ValueError):
            time.sleep(min(max(timeout_s, 0.0), 0.001))

    def close(self) -> None:
        try:
            self.transport.close()
        except Exception:  # noqa: BLE001
            pass
