"""PymavlinkLink's requests: commands, modes, arming, takeoff, parameters, stream requests and
prepare_offboard (a mixin: state lives in PymavlinkLink.__init__; everything is sent through
its _send and tracked in its Requests)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.dialect import (CMD_COMPONENT_ARM_DISARM, CMD_DO_SET_MODE, CMD_NAV_TAKEOFF, CMD_REQUEST_MESSAGE,
                              CMD_SET_MESSAGE_INTERVAL)
from offboard.link.base import Pending, refused
from offboard.link.params import ParamSet, PrepareOffboard, encode_value
from offboard.link.pymavlink_rx import (AHRS2_ID, ATT_QUAT_ID, EKF_STATUS_REPORT_ID, ESTIMATOR_STATUS_ID,
                                        EXT_SYS_STATE_ID, GPS_RAW_INT_ID, HEARTBEAT_ID, LOCAL_POS_ID,
                                        RC_CHANNELS_ID, SYS_STATUS_ID, VFR_HUD_ID)
from offboard.link.results import Result
from offboard.link.truth import MSG_GPS_GLOBAL_ORIGIN

# What an autopilot streams on our link that no part of the product reads (PX4's onboard link
# sends both by default, beside the LOCAL_POSITION_NED we use): stopped at connect. ATTITUDE is
# stopped too, once ATTITUDE_QUATERNION is seen streaming (pymavlink_rx.py).
UNREAD_STREAMS = (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_ODOMETRY)
# MAV_CMD_SET_MESSAGE_INTERVAL param2: -1 stops a stream, 0 gives it back its default rate
INTERVAL_STOP = -1.0
INTERVAL_DEFAULT = 0.0


class MavlinkCommands:
    """Requests over MAVLink; each returns a Pending resolved by the vehicle's answer."""

    def command_long(self, command: int, params: tuple[float, ...], now_s: float, what: str,
                     timeout_s: float = 1.5) -> Pending:
        """COMMAND_LONG; the returned Pending is resolved by the matching COMMAND_ACK (a newer
        command with the same id SUPERSEDES it)."""
        self._now_s = now_s
        p = list(params) + [0.0] * (7 - len(params))
        ts, tc = self._target()
        self._send(self.mav.command_long_encode(ts, tc, command, 0, *[float(x) for x in p]))
        return self._cmds.add(Pending(what, now_s, timeout_s), ("cmd", command), "no COMMAND_ACK")

    def set_mode(self, generic: str, now_s: float) -> Pending:
        d = self.dialect
        if d is None:
            return refused(f"mode {generic}", now_s, Result.NO_VEHICLE, "no vehicle identified")
        if generic not in d.modes:
            return refused(f"mode {generic}", now_s, Result.UNSUPPORTED, f"no {d.label} mode for {generic!r}")
        return self.command_long(CMD_DO_SET_MODE, d.set_mode_params(generic), now_s,
                                 f"mode {generic} ({d.label} {d.mode_name(d.custom_mode(generic))})")

    def arm(self, arm: bool, now_s: float) -> Pending:
        return self.command_long(CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0,), now_s,
                                 "arm" if arm else "disarm")

    def takeoff(self, alt_m: float, now_s: float) -> Pending:
        """The autopilot's own takeoff to alt_m above home (call in the 'takeoff' mode, armed)."""
        nan = float("nan")
        d = self.dialect
        if d is not None and d.takeoff_alt_param is not None:
            # PX4 climbs to MIS_TAKEOFF_ALT when the altitude is NaN
            self.set_param(d.takeoff_alt_param, alt_m, now_s)
            return self.command_long(CMD_NAV_TAKEOFF, (nan, 0.0, 0.0, nan, nan, nan, nan), now_s,
                                     f"takeoff to {alt_m:g} m")
        return self.command_long(CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt_m), now_s,
                                 f"takeoff to {alt_m:g} m")

    def request_param(self, name: str, now_s: float) -> None:
        ts, tc = self._target()
        self._now_s = now_s
        self._send(self.mav.param_request_read_encode(ts, tc, name.encode(), -1))

    def set_param(self, name: str, value: float, now_s: float, timeout_s: float = 1.5) -> Pending:
        """PARAM_SET with the type the autopilot reported (PX4 integers bytewise); ACCEPTED when
        PARAM_VALUE echoes the value with that type, FAILED when the echo differs."""
        return self._write_param(name, value, now_s, timeout_s).pend

    def _write_param(self, name: str, value: float, now_s: float, timeout_s: float = 1.5) -> ParamSet:
        ts, tc = self._target()
        self._now_s = now_s
        d = self.dialect
        ptype = self.store.type_of(name, d)
        raw = encode_value(value, ptype, bool(d and d.param_bytewise))
        self._send(self.mav.param_set_encode(ts, tc, name.encode(), raw, ptype))
        pend = self._cmds.add(Pending(f"set {name}={value:g}", now_s, timeout_s), ("param", name),
                              "no PARAM_VALUE echo")
        s = ParamSet(pend, name, float(value), ptype)
        self._param_sets[name] = s
        return s

    def request_telemetry(self, rate_hz: float, now_s: float) -> None:
        """SET_MESSAGE_INTERVAL for what an observation needs (p3 = 0: ArduPilot denies others):
        attitude, position/velocity, the IMU's specific force, landed state, HEARTBEAT (faster
        than 1 Hz: a pilot's mode switch is seen within 0.1 s), RC_CHANNELS (is there a pilot?),
        the simulator's truth (answered only by a SITL), the estimator's status and sensor
        health for the ready phase (PX4 streams SYS_STATUS by default; ArduPilot's own
        summary is EKF_STATUS_REPORT, and its GPS_RAW_INT says whether it has a GPS at all: without
        one, its baro height, AHRS2 and VFR_HUD); and GPS_GLOBAL_ORIGIN once."""
        d = self.dialect
        streams = [(ATT_QUAT_ID, rate_hz), (LOCAL_POS_ID, min(rate_hz, 50.0)), (EXT_SYS_STATE_ID, 5.0),
                   (HEARTBEAT_ID, self.heartbeat_hz)]
        if d is not None:
            streams += [(d.imu_msg, rate_hz), (RC_CHANNELS_ID, 2.0), (d.truth_msg, min(rate_hz, 50.0))]
            streams += [(ESTIMATOR_STATUS_ID, 1.0)] if d.name == "px4" else \
                [(EKF_STATUS_REPORT_ID, 1.0), (SYS_STATUS_ID, 1.0), (GPS_RAW_INT_ID, 1.0)]
            if self.gps_absent:
                streams += [(AHRS2_ID, min(rate_hz, 50.0)), (VFR_HUD_ID, min(rate_hz, 50.0))]
        for msg_id, hz in streams:
            # one COMMAND_ACK per MAV_CMD: each request supersedes the one before (none is waited on)
            self.command_long(CMD_SET_MESSAGE_INTERVAL, (msg_id, 1e6 / hz, 0.0), now_s,
                              f"interval {msg_id} {hz:g} Hz")
        for msg_id in dict.fromkeys(UNREAD_STREAMS + tuple(self.stopped_streams)):
            self.stop_stream(msg_id, now_s)  # again on every request: a command may have been lost
        self.request_origin(now_s)

    def stop_stream(self, msg_id: int, now_s: float) -> None:
        """SET_MESSAGE_INTERVAL(msg_id, -1): a stream nothing reads; given back by restore_streams."""
        if msg_id not in self.stopped_streams:
            self.stopped_streams.append(msg_id)
        self.command_long(CMD_SET_MESSAGE_INTERVAL, (float(msg_id), INTERVAL_STOP, 0.0), now_s, f"stop {msg_id}")

    def restore_streams(self, now_s: float) -> list[int]:
        """SET_MESSAGE_INTERVAL(msg_id, 0) for every stream stop_stream stopped: the autopilot's
        default rate (for a stream it does not send by default, none). Never raises."""
        ids = list(self.stopped_streams)
        self.stopped_streams.clear()
        for msg_id in ids:
            try:
                self.command_long(CMD_SET_MESSAGE_INTERVAL, (float(msg_id), INTERVAL_DEFAULT, 0.0), now_s,
                                  f"default interval {msg_id}")
            except Exception:  # noqa: BLE001 - called on the way out
                pass
        return ids

    def request_origin(self, now_s: float) -> None:
        """MAV_CMD_REQUEST_MESSAGE(GPS_GLOBAL_ORIGIN): the local frame's geodetic origin."""
        self._origin_asked_s = now_s
        self.command_long(CMD_REQUEST_MESSAGE, (float(MSG_GPS_GLOBAL_ORIGIN),), now_s, "request GPS_GLOBAL_ORIGIN")

    def prepare_offboard(self, now_s: float) -> Pending:
        """Make the autopilot ready for rate setpoints; ACCEPTED once every parameter is right,
        FAILED naming the parameter that could not be applied.

        ArduPilot: GUID_OPTIONS bit 3 (thrust is throttle, not a climb rate). Both: the
        offboard-loss timeout (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT) is cut to
        offboard_loss_timeout_s, because until it expires the autopilot keeps flying our last
        body RATES: at 1 rad/s the default 1 s (PX4) / 3 s (ArduPilot) is a flip."""
        d = self.dialect
        if d is None:
            return refused("prepare offboard", now_s, Result.NO_VEHICLE, "no vehicle identified")
        checks = d.offboard_param_checks(self.offboard_loss_timeout_s)
        pend = Pending("prepare offboard (" + ", ".join(c.name for c in checks) + ")", now_s, 4.0)
        self._prep = PrepareOffboard(pend, checks)
        for c in checks:
            self._prep_step(c.name, now_s)
        return pend

    def _prep_step(self, name: str, now_s: float) -> None:
        if self._prep is not None:
            self._prep.step(name, self.store, now_s, lambda n: self.request_param(n, now_s),
                            lambda n, v: self._write_param(n, v, now_s), self.changed_params)

    def restore_params(self, now_s: float) -> list[str]:
        """Set back what prepare_offboard changed (see VehicleLink.restore_params)."""
        names = []
        try:
            for name, value in list(self.changed_params.items()):
                self._restores.append(self.set_param(name, value, now_s))  # failures said in service
                names.append(name)
            self.changed_params.clear()
        except Exception:  # noqa: BLE001 - called on the way out, must not raise
            pass
        return names
