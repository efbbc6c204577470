"""PymavlinkLink's receive side: one decoded message -> state (identity, samples, answers,
parameters) and at most one Observation (a mixin: state lives in PymavlinkLink.__init__).
Only the identified vehicle's (system, component) is listened to; other systems are counted.

Without a GPS (GPS_RAW_INT fix_type 0, NO_GPS, or SYS_STATUS with no GPS sensor present, for
NO_GPS_CONFIRM_S: the autopilot has none) and while its estimator reports no horizontal position,
`no_position` is True and the estimate the observations pair with is vertical only: the height
and vertical speed of LOCAL_POSITION_NED where it still comes (PX4: EKF2's fake position holds
north and east), else AHRS2's altitude (ArduPilot: the baro's height above where it booted,
home being unset) with VFR_HUD's climb rate (the EKF's vertical speed). Its north and east
position and velocity are 0 and mean "unknown" (readers check `no_position`). The truth is then
anchored to it at arming, so the target and the virtual camera are both relative to where the
vehicle armed."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link import identity
from offboard.link.base import EstimatorStatus, SensorHealth
from offboard.frames import euler_to_quat
from offboard.link.truth import MSG_GPS_GLOBAL_ORIGIN, MSG_HIL_STATE_QUATERNION, MSG_SIM_STATE
from offboard.types import Observation

G_M_S2 = 9.80665
MG_TO_M_S2 = G_M_S2 / 1000.0  # ArduPilot's RAW_IMU / SCALED_IMU accelerations are in mG
HIGHRES_IMU_ID = mavlink.MAVLINK_MSG_ID_HIGHRES_IMU
RAW_IMU_ID = mavlink.MAVLINK_MSG_ID_RAW_IMU
SCALED_IMU_ID = mavlink.MAVLINK_MSG_ID_SCALED_IMU
RC_CHANNELS_ID = mavlink.MAVLINK_MSG_ID_RC_CHANNELS

ATT_QUAT_ID = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
LOCAL_POS_ID = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ATTITUDE_ID = mavlink.MAVLINK_MSG_ID_ATTITUDE
EXT_SYS_STATE_ID = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
HEARTBEAT_ID = mavlink.MAVLINK_MSG_ID_HEARTBEAT
ESTIMATOR_STATUS_ID = mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS
EKF_STATUS_REPORT_ID = mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT
SYS_STATUS_ID = mavlink.MAVLINK_MSG_ID_SYS_STATUS
GPS_RAW_INT_ID = mavlink.MAVLINK_MSG_ID_GPS_RAW_INT
AHRS2_ID = mavlink.MAVLINK_MSG_ID_AHRS2
VFR_HUD_ID = mavlink.MAVLINK_MSG_ID_VFR_HUD
GPS_FIX_TYPE_NO_GPS = 0
NO_GPS_CONFIRM_S = 3.0   # a GPS is detected within this after boot (ArduCopter SITL: ~1 s)
SENSOR_GPS = mavlink.MAV_SYS_STATUS_SENSOR_GPS
POS_HORIZ_REL_FLAG = mavlink.ESTIMATOR_POS_HORIZ_REL


class MavlinkReceiver:
    """Message handlers; _handle is called for every parsed message, inside poll's try."""

    _no_gps_since_s: float | None = None   # since when every GPS report said: no GPS (host s)
    _position_seen = False        # a LOCAL_POSITION_NED has come
    _climb_m_s: float | None = None   # VFR_HUD.climb (m/s, up)
    _was_armed = False

    @property
    def gps_absent(self) -> bool:
        """Every GPS report for NO_GPS_CONFIRM_S said there is no GPS: an autopilot says so of
        a GPS it has not detected yet too, in its first seconds."""
        since, last = self._no_gps_since_s, self._last_rx_s
        return since is not None and last is not None and last - since >= NO_GPS_CONFIRM_S

    def _gps_report(self, absent: bool, now_s: float) -> None:
        if not absent:
            self._no_gps_since_s = None
        elif self._no_gps_since_s is None:
            self._no_gps_since_s = now_s

    @property
    def no_position(self) -> bool:
        """The autopilot has no GPS and no horizontal position: observations carry a height only."""
        est = getattr(self, "estimator", None)
        return self.gps_absent and not (est is not None and est.flags & POS_HORIZ_REL_FLAG)

    def _handle(self, m, now_s: float) -> Observation | None:
        # per message: the header's fields read directly (= get_msgId(), get_srcSystem(), ...)
        h = m._header
        mid = h.msgId
        if mid < 0:  # MAVLink_bad_data (a refused signature is counted in stats.unsigned)
            if "signature" not in str(getattr(m, "reason", "")):
                self.stats.rx_bad += 1
            return None
        src = (h.srcSystem, h.srcComponent)
        if mid == HEARTBEAT_ID:
            return self._on_heartbeat(m, src, now_s)
        if not self.ident.is_own(*src):
            if self.info is not None and src[0] != self.info.system_id:
                self.ident.foreign(src[0], src[1], m._type)
            return None  # someone else on the link (a GCS, another vehicle), or not identified yet
        self._last_rx_s = now_s
        stats = self.stats
        stats.rx_messages += 1
        t = m._type
        stats.by_type[t] = stats.by_type.get(t, 0) + 1
        self._rate_window[mid] = self._rate_window.get(mid, 0) + 1
        if mid == ATT_QUAT_ID:
            self._last_quat_t = m.time_boot_ms * 1e-3
            return self.asm.attitude(m.time_boot_ms * 1e-3, (m.q1, m.q2, m.q3, m.q4),
                                     (m.rollspeed, m.pitchspeed, m.yawspeed), now_s)
        if mid == ATTITUDE_ID:
            t_s = m.time_boot_ms * 1e-3
            if self._last_quat_t is not None and abs(t_s - self._last_quat_t) < 0.5:
                # ATTITUDE_QUATERNION is streaming: use it, not Euler angles, and stop these
                if ATTITUDE_ID not in self.stopped_streams:
                    self.stop_stream(ATTITUDE_ID, now_s)
                return None
            return self.asm.attitude(t_s, euler_to_quat(m.roll, m.pitch, m.yaw),
                                     (m.rollspeed, m.pitchspeed, m.yawspeed), now_s)
        if mid == LOCAL_POS_ID:
            self._position_seen = True
            if self.no_position:   # north and east are not an estimate: only the height is
                self.asm.on_posvel(m.time_boot_ms * 1e-3, (0.0, 0.0, m.vz), (0.0, 0.0, m.z))
            else:
                self.asm.on_posvel(m.time_boot_ms * 1e-3, (m.vx, m.vy, m.vz), (m.x, m.y, m.z))
            return None
        if mid == AHRS2_ID or mid == VFR_HUD_ID or mid == GPS_RAW_INT_ID:
            return self._on_height_source(m, mid, now_s)
        if mid == HIGHRES_IMU_ID:     # PX4: m/s^2, FRD, time_usec since boot
            self.asm.on_imu(m.time_usec * 1e-6, (m.xacc, m.yacc, m.zacc))
            return None
        if mid == RAW_IMU_ID or mid == SCALED_IMU_ID:  # ArduPilot: mG, FRD
            t_s = m.time_usec * 1e-6 if mid == RAW_IMU_ID else m.time_boot_ms * 1e-3
            self.asm.on_imu(t_s, (m.xacc * MG_TO_M_S2, m.yacc * MG_TO_M_S2, m.zacc * MG_TO_M_S2))
            return None
        if mid == MSG_HIL_STATE_QUATERNION:
            if self._truth.on_hil_state_quaternion(m, now_s, self.pos_ned_m) is not None:
                self.stats.truth_samples += 1
            return None
        if mid == MSG_SIM_STATE:
            t_s = self.asm.newest_t_s
            if t_s is not None and self._truth.on_sim_state(m, t_s, now_s, self.pos_ned_m) is not None:
                self.stats.truth_samples += 1
            return None
        if mid == MSG_GPS_GLOBAL_ORIGIN:
            self._truth.on_origin(m.latitude, m.longitude, m.altitude)
            return None
        if mid == RC_CHANNELS_ID:
            # RSSI 0 = no signal, 255 = unknown (an RC link that does not report it)
            self.rc_present = m.chancount > 0 and m.rssi > 0
            # (chancount, rssi, chan1..18 raw us): whether a pilot has the sticks is the
            # runtime's question (offboard.runtime.hold), asked of the throttle channel
            self.rc_input = (m.chancount, m.rssi, tuple(getattr(m, f"chan{i}_raw") for i in range(1, 19)))
            return None
        if mid == mavlink.MAVLINK_MSG_ID_COMMAND_ACK:
            self._cmds.answer(("cmd", m.command), m.result)
            return None
        if mid == mavlink.MAVLINK_MSG_ID_PARAM_VALUE:
            self._on_param(m, now_s)
            return None
        if mid == ESTIMATOR_STATUS_ID:
            self.estimator = EstimatorStatus(now_s, "ESTIMATOR_STATUS", m.flags, m.vel_ratio, m.pos_horiz_ratio,
                                             m.mag_ratio)
            return None
        if mid == EKF_STATUS_REPORT_ID:
            self.estimator = EstimatorStatus(now_s, "EKF_STATUS_REPORT", m.flags, m.velocity_variance,
                                             m.pos_horiz_variance, m.compass_variance)
            return None
        if mid == SYS_STATUS_ID:
            self._gps_report(not m.onboard_control_sensors_present & SENSOR_GPS, now_s)
            self.sensors = SensorHealth(m.onboard_control_sensors_present, m.onboard_control_sensors_enabled,
                                        m.onboard_control_sensors_health)
            return None
        if mid == EXT_SYS_STATE_ID:
            self._landed_state = m.landed_state
            return None
        if mid == mavlink.MAVLINK_MSG_ID_STATUSTEXT:
            text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
            self.statustext.append((now_s, m.severity, text.rstrip("\x00")))
            del self.statustext[:-50]
        return None

    def _on_height_source(self, m, mid: int, now_s: float) -> None:
        """GPS_RAW_INT (is there a GPS?), VFR_HUD (climb) and AHRS2 (baro height): without a
        position, each AHRS2 is a vertical-only estimate at the newest vehicle time (AHRS2 has no
        time stamp of its own)."""
        if mid == GPS_RAW_INT_ID:
            self._gps_report(m.fix_type == GPS_FIX_TYPE_NO_GPS, now_s)
        elif mid == VFR_HUD_ID:
            self._climb_m_s = float(m.climb)
        elif self.no_position and not self._position_seen and self._climb_m_s is not None:
            t_s = self._last_quat_t if self._last_quat_t is not None else self.asm.newest_t_s
            if t_s is not None:
                self.asm.on_posvel(t_s, (0.0, 0.0, -self._climb_m_s), (0.0, 0.0, -float(m.altitude)))
        return None

    def _on_heartbeat(self, m, src: tuple[int, int], now_s: float) -> None:
        found = self.ident.on_heartbeat(src[0], src[1], m.autopilot, m.type, m.base_mode, m.custom_mode)
        if found == identity.IGNORED:
            return None
        if found == identity.NEW:
            # ask once for what we need to know; repeated later by the runtime if missing
            d = self.dialect
            self.request_param(d.hover_param, now_s)
            for c in d.offboard_param_checks(self.offboard_loss_timeout_s):
                if c.name != d.offboard_loss_param:
                    self.request_param(c.name, now_s)  # ArduPilot GUID_OPTIONS
        self._last_rx_s = now_s
        self._last_hb_s = now_s
        armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        if armed and not self._was_armed and self.no_position:
            self._truth.origin = None   # no EKF origin: the truth is re-anchored where it armed
        self._was_armed = armed
        self.stats.rx_messages += 1
        self.stats.by_type["HEARTBEAT"] = self.stats.by_type.get("HEARTBEAT", 0) + 1
        return None

    def _on_param(self, m, now_s: float) -> None:
        name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        value = self.store.on_value(name, float(m.param_value), int(m.param_type), self.dialect)
        s = self._param_sets.get(name)
        if s is not None:
            s.on_echo(value, int(m.param_type))
        if self._prep is not None and name in self._prep.names():
            self._prep_step(name, now_s)
