"""The MAVLink endpoint of the simulated autopilot: bytes in -> dispatch, messages out -> bytes.

Parses any fragmentation of MAVLink v1/v2 bytes (garbage counted in `rx_dropped`, never
raised), routes each message to the autopilot (commands, parameters, setpoints, SET_MODE) or
handles it here (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE), and encodes what the autopilot and the
streams emit as MAVLink v2 from (sysid, compid 1). The flavour rules it applies come from the
autopilot class (DEFAULT_RATES_US, INTERVAL_P3_MUST_BE_ZERO, mode_from_set_mode).
"""

from __future__ import annotations

from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.messages import Telemetry
from sitl.protocol import MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED, finite
from sitl.streams import StreamScheduler

STREAMABLE = ("HEARTBEAT", "ATTITUDE", "ATTITUDE_QUATERNION", "HIGHRES_IMU", "LOCAL_POSITION_NED",
              "ODOMETRY", "SYS_STATUS", "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "HOME_POSITION",
              "ATTITUDE_TARGET")
MSG_ID = {n: getattr(mavlink, f"MAVLINK_MSG_ID_{n}") for n in STREAMABLE}
MSG_ID["AUTOPILOT_VERSION"] = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
ID_MSG = {v: k for k, v in MSG_ID.items()}
MIN_INTERVAL_US = 2500   # ArduPilot caps at its loop rate (~400 Hz); PX4 at its link rate budget


def _decoder() -> Any:
    rx = mavlink.MAVLink(None, srcSystem=0, srcComponent=0)
    rx.robust_parsing = True
    return rx


class MavEndpoint:
    """One autopilot's MAVLink side: a decoder, the dispatch, the streams, an encoder."""

    def __init__(self, ap: Any, telemetry: Telemetry, clock_us: Callable[[], int]):
        self.ap = ap
        self.telemetry = telemetry
        self.clock_us = clock_us
        self.streams = StreamScheduler(ap.DEFAULT_RATES_US)
        self._mav = mavlink.MAVLink(None, srcSystem=ap.sysid, srcComponent=1)
        self._mav.robust_parsing = True
        self._rx = _decoder()
        self.out = bytearray()
        self.rx_count = 0
        self.rx_dropped = 0
        self.tx_count = 0

    # --- output -----------------------------------------------------------------------------
    def emit(self, msg: Any) -> None:
        self.out += msg.pack(self._mav)
        self.tx_count += 1

    def flush_outbox(self) -> None:
        box = self.ap.outbox
        for m in box:
            self.emit(m)
        box.clear()

    def send_due(self, t_us: int) -> None:
        build = self.telemetry.build
        for name in self.streams.due(t_us):
            self.emit(build(name, t_us))

    def take_output(self) -> bytes:
        out = bytes(self.out)
        self.out.clear()
        return out

    # --- input ------------------------------------------------------------------------------
    def receive(self, data: bytes) -> None:
        """Parse and handle client bytes now; replies wait in the output until taken."""
        try:
            msgs = self._rx.parse_buffer(bytes(data))
        except Exception:  # pymavlink raises on some malformed frames even when robust
            self.rx_dropped += 1
            self._rx = _decoder()
            return
        if not msgs:
            return
        for m in msgs:
            try:
                self.handle(m)
            except Exception:  # hostile content must never stop the vehicle
                self.rx_dropped += 1
        self.flush_outbox()

    def handle(self, m: Any) -> None:
        mtype = m.get_type()
        if mtype == "BAD_DATA" or mtype.startswith("UNKNOWN"):
            self.rx_dropped += 1
            return
        self.rx_count += 1
        ap = self.ap
        tsys = getattr(m, "target_system", None)
        if tsys not in (None, 0, ap.sysid):
            return
        if mtype == "SET_ATTITUDE_TARGET":
            ap.handle_attitude_target(m)
        elif mtype == "COMMAND_LONG":
            p = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
            self.command(m.command, p, m)
        elif mtype == "COMMAND_INT":
            p = [m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z]
            self.command(m.command, p, m)
        elif mtype in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            ap.handle_param(m, mtype)
        elif mtype == "SET_MODE":
            mode = ap.mode_from_set_mode(m.custom_mode)
            if mode is None:
                ap.ack(mavlink.MAVLINK_MSG_ID_SET_MODE, MAV_RESULT_FAILED, m)
            else:
                ap.request_mode(mode, mavlink.MAVLINK_MSG_ID_SET_MODE, m)
        # REQUEST_DATA_STREAM (deprecated), HEARTBEAT, TIMESYNC and everything else: ignored

    def command(self, command: int, p: list[float], m: Any) -> None:
        ap = self.ap
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._set_interval(p, m)
        elif command in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            mid = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION if command != mavlink.MAV_CMD_REQUEST_MESSAGE \
                else (int(p[0]) if finite(p[0]) else -1)
            if mid not in ID_MSG:
                ap.ack(command, MAV_RESULT_DENIED, m)
                return
            ap.ack(command, MAV_RESULT_ACCEPTED, m)
            self.emit(self.telemetry.build(ID_MSG[mid], self.clock_us()))
        else:
            ap.handle_command(command, p, m)

    def _set_interval(self, p: list[float], m: Any) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: p1 message id, p2 interval (us; 0 default, -1 off)."""
        ap = self.ap
        command = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        if not finite(p[0], p[1]) or int(p[0]) not in ID_MSG or ID_MSG[int(p[0])] == "AUTOPILOT_VERSION":
            ap.ack(command, MAV_RESULT_DENIED, m)
            return
        if ap.INTERVAL_P3_MUST_BE_ZERO and p[2] != 0.0:
            ap.ack(command, MAV_RESULT_DENIED, m)   # param3 (response target) must be 0
            return
        name = ID_MSG[int(p[0])]
        iv = p[1]
        if iv == 0:
            us = ap.DEFAULT_RATES_US.get(name, 0)
        elif iv < 0:
            us = 0
        else:
            us = max(int(iv), MIN_INTERVAL_US)
        self.streams.set_interval(name, us, self.clock_us())
        ap.ack(command, MAV_RESULT_ACCEPTED, m)
