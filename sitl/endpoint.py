"""The MAVLink endpoint of the simulated autopilot: bytes in -> dispatch, messages out -> bytes.

Parses any fragmentation of MAVLink v1/v2 bytes (garbage counted in `rx_dropped`, never
raised), routes each message to the autopilot (commands, parameters, setpoints, SET_MODE) or
handles it here (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE), and encodes what the autopilot and the
streams emit as MAVLink v2 from (sysid, compid 1). The flavour rules it applies come from the
autopilot class (STREAMS, DEFAULT_RATES_US, INTERVAL_P3_MUST_BE_ZERO, mode_from_set_mode).
Unsigned, the bytes are framed and whole valid input frames decoded by sitl.wire (pymavlink's
bytes and objects, less CPU; `wire_tx` / `wire_rx` count what it did); with a signing key
everything goes through pymavlink.

SET_MESSAGE_INTERVAL as both autopilots read param2: -1 stops the stream, 0 gives it back its
default rate (the flavour's boot rate, RC streams included once RC is present; none for a
stream not sent by default), a positive value is the interval in us.

Signing (MAVLink 2, pymavlink's implementation): given a key, every output is signed and every
input must carry a valid signature with a fresh timestamp; anything else (unsigned, wrong key,
replayed) is dropped before dispatch and counted in `rx_unsigned` (no ACK, no PARAM_VALUE),
except RADIO_STATUS / RADIO, which ArduPilot's GCS_Signing also accepts unsigned. The signing
timestamp starts from the wall clock (10 us units since 2015-01-01, as the MAVLink spec asks),
so signed output is not byte-reproducible across runs; unsigned output is.
"""

from __future__ import annotations

import time
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.foreign import ForeignSystem
from sitl.messages import Telemetry
from sitl.options import SimOptions
from sitl.protocol import MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED, finite
from sitl.streams import StreamScheduler
from sitl.wire import Spec, frame, parse, spec

KNOWN = ("HEARTBEAT", "ATTITUDE", "ATTITUDE_QUATERNION", "HIGHRES_IMU", "LOCAL_POSITION_NED",
         "ODOMETRY", "SYS_STATUS", "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "HOME_POSITION",
         "ATTITUDE_TARGET", "AUTOPILOT_VERSION", "HIL_STATE_QUATERNION", "SIM_STATE",
         "GPS_GLOBAL_ORIGIN", "RAW_IMU", "SCALED_IMU", "GPS_RAW_INT", "EKF_STATUS_REPORT", "RC_CHANNELS",
         "ESTIMATOR_STATUS", "VFR_HUD", "AHRS2", "SCALED_PRESSURE")
MSG_ID = {n: getattr(mavlink, f"MAVLINK_MSG_ID_{n}") for n in KNOWN}
ID_MSG = {v: k for k, v in MSG_ID.items()}
MIN_INTERVAL_US = 2500   # ArduPilot caps at its loop rate (~400 Hz); PX4 at its link rate budget
UNSIGNED_OK = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO})
SIGNING_EPOCH_UNIX_S = 1420070400    # 2015-01-01T00:00:00Z


def _decoder(key: bytes | None) -> Any:
    rx = mavlink.MAVLink(None, srcSystem=0, srcComponent=0)
    rx.robust_parsing = True
    if key is not None:
        rx.signing.secret_key = key
        rx.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_OK
    return rx


class MavEndpoint:
    """One autopilot's MAVLink side: a decoder, the dispatch, the streams, an encoder."""

    def __init__(self, ap: Any, telemetry: Telemetry, clock_us: Callable[[], int],
                 options: SimOptions | None = None):
        opts = options or SimOptions()
        self.ap = ap
        self.telemetry = telemetry
        self.clock_us = clock_us
        rates = dict(ap.DEFAULT_RATES_US)
        if ap.rc_present and "RC_CHANNELS" in ap.DEFAULT_RC_RATES_US:
            rates.update(ap.DEFAULT_RC_RATES_US)
        self.foreign = ForeignSystem(opts.foreign_heartbeat, ap, telemetry) if opts.foreign_heartbeat else None
        if self.foreign is not None:
            rates.update(self.foreign.rates_us)
        self.streams = StreamScheduler(rates)
        self._key = opts.signing_key
        self._mav = mavlink.MAVLink(None, srcSystem=ap.sysid, srcComponent=1)
        self._mav.robust_parsing = True
        if self._key is not None:
            self._mav.signing.secret_key = self._key
            self._mav.signing.sign_outgoing = True
            self._mav.signing.timestamp = int((time.time() - SIGNING_EPOCH_UNIX_S) * 1e5)
        self._rx = _decoder(self._key)
        # unsigned output is framed by sitl.wire (pymavlink's bytes without its objects); signed
        # output stays with pymavlink (signature, timestamp, incompat flag)
        self._fast = self._key is None
        self.wire_tx = 0         # frames sitl.wire encoded
        self.wire_rx = 0         # messages sitl.wire decoded
        self._sysid = ap.sysid
        self.out = bytearray()
        self.rx_count = 0
        self.rx_dropped = 0
        self.rx_unsigned = 0     # dropped for a missing or bad signature (signing on)
        self.tx_count = 0

    def rc_connected(self) -> None:
        """RC appeared (the pilot stand-in): start the flavour's RC streams if not running."""
        for name, us in self.ap.DEFAULT_RC_RATES_US.items():
            if self.streams.interval_us(name) <= 0:
                self.streams.set_interval(name, us, self.clock_us())

    # --- output -----------------------------------------------------------------------------
    def emit(self, msg: Any) -> None:
        """Encode a pymavlink message object (None: nothing to send)."""
        if msg is None:
            return
        if self._fast:
            s = spec(type(msg))
            self.emit_fields(s, s.getter(msg))
            return
        self.out += msg.pack(self._mav)
        # pack() leaves the sequence alone (pymavlink's send() steps it): step it as an
        # autopilot does, so a receiver can count lost packets from the gaps
        self._mav.seq = (self._mav.seq + 1) % 256
        self.tx_count += 1

    def emit_fields(self, s: Spec, fields: Any) -> None:
        """Encode a message from its constructor arguments. Hot path (every telemetry message):
        must stay byte-identical to `emit(s.cls(*fields))`, i.e. pymavlink's pack + seq step."""
        if not self._fast:
            self.emit(s.cls(*fields))
            return
        mav = self._mav
        seq = mav.seq
        self.out += frame(s, s.payload(*fields), seq, self._sysid, 1)
        mav.seq = (seq + 1) % 256
        self.tx_count += 1
        self.wire_tx += 1

    def flush_outbox(self) -> None:
        box = self.ap.outbox
        for m in box:
            self.emit(m)
        box.clear()

    def send_due(self, t_us: int) -> None:
        build = self.telemetry.build
        fast = self.telemetry.fields
        for name in self.streams.due(t_us):
            entry = fast.get(name)
            if entry is not None:       # built as arguments, encoded without a pymavlink object
                f = entry[0](t_us)
                if f is not None:
                    self.emit_fields(entry[1], f)
            elif name.startswith("FOREIGN_"):
                self.out += self.foreign.pack(name, t_us)
            else:
                self.emit(build(name, t_us))

    def take_output(self) -> bytes:
        out = bytes(self.out)
        self.out.clear()
        return out

    # --- input ------------------------------------------------------------------------------
    def receive(self, data: bytes) -> None:
        """Parse and handle client bytes now; replies wait in the output until taken."""
        # whole valid unsigned frames with nothing pending in the parser: sitl.wire decodes them
        # to the same objects without pymavlink's byte-at-a-time state machine; anything else
        # (and all signed input) goes to pymavlink
        msgs = parse(data) if self._fast and self._rx.buf_len() == 0 else None
        if msgs is not None:
            self.wire_rx += len(msgs)
        else:
            try:
                msgs = self._rx.parse_buffer(bytes(data))
            except Exception:  # pymavlink raises on some malformed frames even when robust
                self.rx_dropped += 1
                self._rx = _decoder(self._key)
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
            if getattr(m, "reason", "") == "Invalid signature":
                self.rx_unsigned += 1
            else:
                self.rx_dropped += 1
            return
        self.rx_count += 1
        ap = self.ap
        tsys = getattr(m, "target_system", None)
        if tsys not in (None, 0, ap.sysid):
            return
        if mtype == "SET_ATTITUDE_TARGET":
            ap.handle_attitude_target(m)
        elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
            ap.handle_position_target(m)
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
            if mid not in ID_MSG or ID_MSG[mid] not in ap.STREAMS | {"AUTOPILOT_VERSION"}:
                ap.ack(command, MAV_RESULT_DENIED, m)
                return
            msg = self.telemetry.build(ID_MSG[mid], self.clock_us())
            ap.ack(command, MAV_RESULT_ACCEPTED if msg is not None else MAV_RESULT_FAILED, m)
            self.emit(msg)
        else:
            ap.handle_command(command, p, m)

    def _set_interval(self, p: list[float], m: Any) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: p1 message id, p2 interval (us; 0 default, -1 off)."""
        ap = self.ap
        command = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        if not finite(p[0], p[1]) or int(p[0]) not in ID_MSG or ID_MSG[int(p[0])] not in ap.STREAMS:
            ap.ack(command, MAV_RESULT_DENIED, m)
            return
        if ap.INTERVAL_P3_MUST_BE_ZERO and p[2] != 0.0:
            ap.ack(command, MAV_RESULT_DENIED, m)   # param3 (response target) must be 0
            return
        name = ID_MSG[int(p[0])]
        iv = p[1]
        if iv == 0:
            us = self._default_interval_us(name)
        elif iv < 0:
            us = 0
        else:
            us = max(int(iv), MIN_INTERVAL_US)
        self.streams.set_interval(name, us, self.clock_us())
        ap.ack(command, MAV_RESULT_ACCEPTED, m)

    def _default_interval_us(self, name: str) -> int:
        """A stream's default interval (us; 0: not sent by default): PX4's per-mode table and
        ArduPilot's stream-rate parameters, as the flavour boots with them."""
        ap = self.ap
        if ap.rc_present and name in ap.DEFAULT_RC_RATES_US:
            return ap.DEFAULT_RC_RATES_US[name]
        return ap.DEFAULT_RATES_US.get(name, 0)
