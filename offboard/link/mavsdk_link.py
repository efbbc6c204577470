"""PX4 and ArduPilot through the `mavsdk` package (native binding 4.x, no mavsdk_server).

The same VehicleLink as PymavlinkLink (base.py): non-blocking, clock-agnostic (the caller's
`now_s`), per-tick methods never raise. What goes through which MAVSDK plugin:
  Telemetry  attitude quaternion (its timestamp_us is the autopilot's time_boot_ms: the
             observation time), angular velocity body, position_velocity_ned, imu; rates
             requested with set_rate_* (MAVSDK sends SET_MESSAGE_INTERVAL with p3 = 0,
             which ArduPilot needs).
  Offboard   set_attitude_rate (deg/s: the only place rad/s FRD is converted), start.
  Action     arm / disarm / hold / land / return_to_launch / takeoff.
  Param      MPC_THR_HOVER / MOT_THST_HOVER, COM_OF_LOSS_T, GUID_OPTIONS, GUID_TIMEOUT
             (blocking calls: run on one worker thread, never on the tick).
  MavlinkDirect  HEARTBEAT as sent (exact custom_mode and armed bit, like PymavlinkLink),
             HEARTBEAT at heartbeat_hz, DO_SET_MODE where Action does not do what we mean on
             ArduCopter (Action.hold is BRAKE there, we hand back in LOITER; GUIDED for the
             takeoff has no Action call).
MAVSDK specifics handled here:
  - Offboard.start() fails with NO_SETPOINT_SET unless set_attitude_rate was called first:
    set_mode('offboard') answers TEMPORARILY_REJECTED until a setpoint went out.
  - MAVSDK re-sends the last setpoint at 20 Hz by itself. When we stop sending (pilot took
    over, link lost, mission over) that re-send would keep flying our last body rates and keep
    the autopilot's offboard-loss failsafe from firing; service() drops the Offboard plugin
    (its deinit stops the re-send, no mode change) once no setpoint came for resend_stop_s.
  - Offboard.start() means GUIDED on ArduPilot (not GUIDED_NOGPS): both count as 'offboard'.
Callbacks run on MAVSDK's thread: they only store tuples under a lock; every Pending is
resolved on the caller's thread (poll/service) from a queue.

Two ways to the vehicle:
  raw (MavsdkLink(transport)): MAVSDK's `raw://` connection over one of our Transports
             (transport.py). Our side does the I/O: bytes read are handed to
             pass_received_raw_bytes and to on_rx (split into whole packets, one per call, as
             PymavlinkLink does: the flight recorder's .tlog); the bytes MAVSDK wants to send
             (subscribe_raw_bytes_to_be_sent, on MAVSDK's thread) go to transport.write and
             on_tx, under one lock. A socket transport is read by a reader thread (select on
             its fd: MAVSDK sees a sample as soon as it arrives, as with its own socket); one
             without a file descriptor (MemoryTransport, PacedTransport) is read on the
             caller's thread in poll / service / wait_readable. Recorder times are on the
             caller's clock (its last now_s plus the monotonic time since).
  direct (MavsdkLink("udpin://...")): MAVSDK opens the socket itself; no raw bytes, so
             nothing for the recorder (tools/bench_link.py times this path).
MAVSDK's console log (`[Info ] ...` on stdout) is routed to the Python logger
"offboard.mavsdk" (mavsdk.log_subscribe, process-wide): debug/info are silent unless logging
is configured, warnings/errors reach stderr through logging's last-resort handler.
Lockstep: MAVSDK's timers (heartbeat, command retries/timeouts, the 20 Hz setpoint re-send,
system timeout) run on its own steady_clock and its parsing is asynchronous (a sample reaches
the callback ~0.2 ms after pass_received_raw_bytes, on its thread); the C API has no clock
to inject. So a MAVSDK link cannot run on simulated time: in-process it is driven in real
time (PacedTransport), never faster.
"""

from __future__ import annotations

import collections
import json
import logging
import math
import queue
import select
import threading
import time
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.errors import LinkError
from offboard.link.base import (RESULT_ACCEPTED, RESULT_DENIED, RESULT_FAILED, RESULT_TEMPORARILY_REJECTED,
                                RESULT_TIMEOUT, RESULT_UNSUPPORTED, LinkStats, Pending, VehicleInfo)
from offboard.dialect import (AP_COPTER_MODES, MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_INVALID,
                              MAV_AUTOPILOT_PX4, MAV_MODE_FLAG_SAFETY_ARMED, PX4, by_name, px4_mode_name)
from offboard.link.identity import MAV_TYPE_ONBOARD_CONTROLLER

HOVER_PARAM = {"px4": "MPC_THR_HOVER", "ardupilot": "MOT_THST_HOVER"}
PX4_GENERIC_NAMES = PX4.mode_names


def offboard_param_checks(autopilot: str, loss_timeout_s: float) -> dict:
    return {c.name: (c.is_ok, c.fixed) for c in by_name(autopilot).offboard_param_checks(loss_timeout_s)}
from offboard.link.transport import Transport
from offboard.safety.watchdog import observation_problem
from offboard.types import Command, Observation

log = logging.getLogger("offboard.mavsdk")

RAD2DEG = 180.0 / math.pi

# generic -> vehicle mode names as seen through MAVSDK (Offboard.start is GUIDED on ArduPilot)
MAVSDK_AP_GENERIC_NAMES = {"offboard": {"GUIDED", "GUIDED_NOGPS"}, "hold": {"LOITER"}, "takeoff": {"GUIDED"},
                           "land": {"LAND"}, "rtl": {"RTL"}}
AP_GUIDED, AP_LOITER = 4, 5

# MAVSDK ActionResult / OffboardResult / MavlinkDirectResult names -> MAV_RESULT
_RESULT_MAP = {"SUCCESS": RESULT_ACCEPTED, "COMMAND_DENIED": RESULT_DENIED,
               "COMMAND_DENIED_LANDED_STATE_UNKNOWN": RESULT_DENIED, "COMMAND_DENIED_NOT_LANDED": RESULT_DENIED,
               "BUSY": RESULT_TEMPORARILY_REJECTED, "NO_SETPOINT_SET": RESULT_TEMPORARILY_REJECTED,
               "UNSUPPORTED": RESULT_UNSUPPORTED, "TIMEOUT": RESULT_TIMEOUT}


def mav_result(mavsdk_result: Any) -> int:
    """A MAVSDK result enum (or its name) -> MAV_RESULT (RESULT_TIMEOUT for no answer)."""
    name = getattr(mavsdk_result, "name", str(mavsdk_result))
    return _RESULT_MAP.get(name, RESULT_FAILED)


def to_mavsdk_url(url: str) -> str:
    """pymavlink-style addresses (udpin:H:P, udpout:H:P, tcp:H:P, /dev/X,BAUD) -> MAVSDK's."""
    if "://" in url:
        return url
    kind, _, rest = url.partition(":")
    if kind in ("udpin", "udp"):
        return f"udpin://{rest}"
    if kind == "udpout":
        return f"udpout://{rest}"
    if kind in ("tcp", "tcpout"):
        return f"tcpout://{rest}"
    if kind == "tcpin":
        return f"tcpin://{rest}"
    if url.startswith("/") or url.upper().startswith("COM"):
        dev, _, baud = url.partition(",")
        return f"serial://{dev}:{baud or 57600}"
    raise LinkError(f"cannot translate {url!r} to a MAVSDK connection URL")


def rate_command_deg_s(cmd: Command) -> tuple[float, float, float, float] | None:
    """Command (rad/s FRD, thrust 0..1) -> (roll, pitch, yaw deg/s, thrust) for AttitudeRate;
    None for a non-finite or out-of-range command (nothing may be sent)."""
    try:
        wx, wy, wz = (float(x) for x in cmd.rate_frd_rad_s)
        th = float(cmd.thrust_norm)
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(x) for x in (wx, wy, wz, th)) or not 0.0 <= th <= 1.0:
        return None
    return wx * RAD2DEG, wy * RAD2DEG, wz * RAD2DEG, th


# MAVSDK lines our own WRONG_TYPE probing in _get_param / _set_param provokes: not news
_EXPECTED_NOISE = ("Wrong type in param", "Comparison type mismatch")
_LOG_LEVELS = {0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR}
_log_routed = False
# "Sending message failed" right after add_any_connection("raw://"): MAVSDK's first heartbeat
# goes out before the raw-bytes subscription is connected (it cannot be subscribed earlier)
_raw_added_mono = -1e9


def _mavsdk_log(level, message, file, line) -> bool:
    """MAVSDK's log callback (any of its threads): to the Python logger, never to stdout."""
    try:
        lvl = _LOG_LEVELS.get(int(level), logging.INFO)
        if lvl >= logging.WARNING and (any(n in message for n in _EXPECTED_NOISE) or (
                "Sending message failed" in message and time.monotonic() - _raw_added_mono < 1.0)):
            lvl = logging.DEBUG
        log.log(lvl, "%s (%s:%s)", message, file, line)
    except Exception:  # noqa: BLE001 - never raise into MAVSDK
        pass
    return True  # MAVSDK prints nothing itself


def route_mavsdk_log(module: Any) -> bool:
    """Install _mavsdk_log once per process (mavsdk.log_subscribe is global). False when the
    module has no log_subscribe (then MAVSDK keeps printing)."""
    global _log_routed
    if _log_routed:
        return True
    sub = getattr(module, "log_subscribe", None)
    if sub is None:
        return False
    try:
        sub(_mavsdk_log)
    except Exception:  # noqa: BLE001
        return False
    _log_routed = True
    return True


class PacketSplitter:
    """Raw bytes (any fragmentation) -> whole MAVLink packets (CRC-checked by pymavlink's
    parser, unknown ids and garbage dropped and counted in `bad`). Not thread-safe: one per
    direction."""

    def __init__(self):
        self.mav = mavlink.MAVLink(None)
        self.mav.robust_parsing = True
        self.bad = 0

    def split(self, data: bytes) -> list[bytes]:
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - robust_parsing should prevent this
            self.bad += 1
            self.mav = mavlink.MAVLink(None)
            self.mav.robust_parsing = True
            return []
        out = []
        for m in msgs:
            if m.get_msgId() < 0:
                self.bad += 1
                continue
            out.append(bytes(m.get_msgbuf()))
        return out


class MavsdkLink:
    """VehicleLink over the mavsdk package.

    url: a Transport (raw mode: our I/O, bytes to on_rx / on_tx), or a MAVSDK connection URL
    or a pymavlink-style one (translated; direct mode, no raw bytes). vel_max_age_s: an
    attitude sample is paired with the newest position/velocity only if they were received
    within this of each other (MAVSDK gives position_velocity_ned no time stamp, so both use
    the monotonic receive clock). offboard_loss_timeout_s: what prepare_offboard sets
    COM_OF_LOSS_T / GUID_TIMEOUT to. use_imu: attach the IMU's specific force when fresh.
    mavsdk_module / plugin_classes: injectable for tests (fakes with the same surface).
    on_rx / on_tx: callbacks (now_s, one whole packet) for the flight recorder (raw mode
    only; they may run on the reader or MAVSDK's thread). rx_thread: read the transport on a
    thread (default: when it has a file descriptor).
    """

    def __init__(self, url: "str | Transport", *, vel_max_age_s: float = 0.3, autopilot: str | None = None,
                 offboard_loss_timeout_s: float = 0.5, heartbeat_hz: float = 10.0, use_imu: bool = True,
                 resend_stop_s: float = 0.2, system_timeout_s: float = -1.0, mavsdk_module: Any = None,
                 plugin_classes: dict[str, Any] | None = None,
                 on_rx: Callable[[float, bytes], None] | None = None,
                 on_tx: Callable[[float, bytes], None] | None = None, rx_thread: bool | None = None):
        self.info: VehicleInfo | None = None
        self.stats = LinkStats()
        self.vel_max_age_s = vel_max_age_s
        self.heartbeat_hz = heartbeat_hz
        self.offboard_loss_timeout_s = offboard_loss_timeout_s
        self.use_imu = use_imu
        self.resend_stop_s = resend_stop_s
        self.params: dict[str, float] = {}
        self.last_drop_reason = ""
        self.on_rx, self.on_tx = on_rx, on_tx   # raw mode only (direct mode has no bytes)
        self._force_autopilot = autopilot
        self._classes = plugin_classes
        self._lock = threading.Lock()
        self._sample_event = threading.Event()
        self._results: collections.deque = collections.deque()
        self._closed = False
        # written by MAVSDK's thread (under _lock)
        self._new_system = None
        self._q: tuple | None = None          # (t_s autopilot, (w, x, y, z), recv_mono)
        self._w: tuple | None = None          # ((p, q, r), recv_mono)
        self._pv: tuple | None = None         # ((n, e, d), (vn, ve, vd), recv_mono)
        self._imu: tuple | None = None        # ((ax, ay, az), recv_mono)
        self._hb: tuple | None = None         # (sysid, compid, autopilot, type, base_mode, custom_mode)
        self._hb_count = 0
        self._rx_count = 0
        self._by_type: dict[str, int] = {}
        # caller's thread only
        self._seen_rx = 0
        self._seen_hb = 0
        self._last_rx_s: float | None = None
        self._last_hb_s: float | None = None
        self._last_q_t: float | None = None
        self._base_mode = 0
        self._mode_name: str | None = None
        self._system = None
        self._plugins: dict[str, Any] = {}
        self._offboard = None
        self._setpoint_set = False           # MAVSDK holds a setpoint (start() allowed)
        self._last_sp_s: float | None = None
        self._pendings: list[Pending] = []
        self._prep: Pending | None = None
        self.changed_params: dict[str, float] = {}  # name -> value before prepare_offboard
        self._jobs: queue.Queue = queue.Queue()
        self._worker = threading.Thread(target=self._work, name="mavsdk-link-worker", daemon=True)

        # raw mode (our transport)
        self.transport: Transport | None = None if isinstance(url, str) else url
        self.raw_rx_bytes = 0
        self.raw_tx_bytes = 0
        self._tx_lock = threading.Lock()
        self._rx_split = PacketSplitter()   # reader's thread (or the caller's)
        self._tx_split = PacketSplitter()   # under _tx_lock
        self._clock_ref: tuple[float, float] | None = None  # (caller's now_s, monotonic then)
        self._rx_stop = threading.Event()
        self._rx_thread: threading.Thread | None = None
        self._rx_threaded = False
        self._raw_sub = None

        self._m = mavsdk_module if mavsdk_module is not None else _load_mavsdk()
        route_mavsdk_log(self._m)
        self._drone = self._m.Mavsdk(self._m.Configuration.create_with_component_type(
            self._m.ComponentType.COMPANION_COMPUTER))
        self.url = "raw://" if self.transport is not None else to_mavsdk_url(url)
        if self.transport is not None:
            global _raw_added_mono
            _raw_added_mono = time.monotonic()
        res = self._drone.add_any_connection(self.url)
        if getattr(res, "name", "SUCCESS") != "SUCCESS" and res != 0:
            self._drone.destroy()
            raise LinkError(f"MAVSDK could not open {self.url}: {res}")
        if self.transport is not None:
            self._raw_sub = self._drone.subscribe_raw_bytes_to_be_sent(self._cb_raw_tx)
            self._rx_threaded = self.transport.fileno() is not None if rx_thread is None else rx_thread
        self._worker.start()
        self._wait_handle = self._drone.first_autopilot_async(system_timeout_s, self._on_system)

    # ---------------------------------------------------------------- MAVSDK thread
    def _on_system(self, system) -> None:
        with self._lock:
            self._new_system = system

    def _now_est(self) -> float:
        """The caller's clock, from any thread: its last now_s plus the monotonic time since."""
        ref = self._clock_ref
        t = time.monotonic()
        return t if ref is None else ref[0] + (t - ref[1])

    def _cb_raw_tx(self, data: bytes) -> None:
        """MAVSDK wants these bytes sent (raw mode; its thread): transport, then recorder."""
        try:
            with self._tx_lock:
                if self._closed:
                    return
                self.transport.write(data)
                self.raw_tx_bytes += len(data)
                rec = self.on_tx
                if rec is not None:
                    now = self._now_est()
                    for pkt in self._tx_split.split(data):
                        try:
                            rec(now, pkt)
                        except Exception:  # noqa: BLE001 - the recorder must not stop the link
                            pass
        except Exception:  # noqa: BLE001 - never raise into MAVSDK
            pass

    # ---------------------------------------------------------------- raw receive (reader or caller's thread)
    def _pump_rx(self) -> bool:
        """Read what the transport has: to MAVSDK first, then the recorder (whole packets).
        True when bytes came. Never raises."""
        if self._closed or self.transport is None:
            return False
        try:
            data = self.transport.read()
            if not data:
                return False
            self._drone.pass_received_raw_bytes(bytes(data))
            self.raw_rx_bytes += len(data)
            rec = self.on_rx
            if rec is not None:
                now = self._now_est()
                for pkt in self._rx_split.split(data):
                    try:
                        rec(now, pkt)
                    except Exception:  # noqa: BLE001
                        pass
            return True
        except Exception:  # noqa: BLE001
            with self._lock:
                self.stats.rx_bad += 1
            return False

    def _rx_loop(self) -> None:
        while not self._rx_stop.is_set():
            fd = None
            try:
                fd = self.transport.fileno()
                if fd is None:
                    self._rx_stop.wait(0.01)  # e.g. a TCP peer went away: nothing to select on
                else:
                    select.select([fd], [], [], 0.05)
            except (OSError, ValueError):
                self._rx_stop.wait(0.01)
            if not self._rx_stop.is_set():
                self._pump_rx()

    def _raw_tick(self, now_s: float) -> None:
        """Caller's thread, every poll / service: note its clock; start the reader thread
        (lazily, so a recorder attached after construction sees the first packets) or read
        the transport here."""
        self._clock_ref = (now_s, time.monotonic())
        if self.transport is None or self._closed:
            return
        if self._rx_threaded:
            if self._rx_thread is None:
                self._rx_thread = threading.Thread(target=self._rx_loop, name="mavsdk-link-rx", daemon=True)
                self._rx_thread.start()
        else:
            self._pump_rx()

    def _rx(self, kind: str) -> None:  # under _lock
        self._rx_count += 1
        self._by_type[kind] = self._by_type.get(kind, 0) + 1

    def _cb_quat(self, q, _ud=None) -> None:
        t = time.monotonic()
        with self._lock:
            self._q = (q.timestamp_us * 1e-6, (q.w, q.x, q.y, q.z), t)
            self._rx("ATTITUDE_QUATERNION")
        self._sample_event.set()

    def _cb_rates(self, w, _ud=None) -> None:
        t = time.monotonic()
        with self._lock:
            self._w = ((w.roll_rad_s, w.pitch_rad_s, w.yaw_rad_s), t)
            self._rx("ANGULAR_VELOCITY_BODY")

    def _cb_posvel(self, pv, _ud=None) -> None:
        t = time.monotonic()
        p, v = pv.position, pv.velocity
        with self._lock:
            self._pv = ((p.north_m, p.east_m, p.down_m), (v.north_m_s, v.east_m_s, v.down_m_s), t)
            self._rx("LOCAL_POSITION_NED")

    def _cb_imu(self, imu, _ud=None) -> None:
        t = time.monotonic()
        a = imu.acceleration_frd
        with self._lock:
            self._imu = ((a.forward_m_s2, a.right_m_s2, a.down_m_s2), t)
            self._rx("IMU")

    def _cb_heartbeat(self, msg, _ud=None) -> None:
        try:
            f = json.loads(msg.fields_json)
            hb = (int(msg.system_id), int(msg.component_id), int(f["autopilot"]), int(f["type"]),
                  int(f["base_mode"]), int(f["custom_mode"]))
        except Exception:  # noqa: BLE001 - a malformed message is dropped, never raised
            with self._lock:
                self.stats.rx_bad += 1
            return
        if hb[2] == MAV_AUTOPILOT_INVALID or hb[3] in (6, MAV_TYPE_ONBOARD_CONTROLLER, 26, 27):
            return  # a GCS, a companion, a camera: not the vehicle
        with self._lock:
            if self._hb is not None and (hb[0], hb[1]) != self._hb[:2]:
                return
            self._hb = hb
            self._hb_count += 1
            self._rx("HEARTBEAT")

    def _resolver(self, pend: Pending, what: str = "") -> Callable:
        """A MAVSDK result callback that queues (pend, MAV_RESULT, message)."""
        def cb(result, *rest) -> None:
            name = getattr(result, "name", str(result))
            self._results.append((pend, mav_result(result), f"MAVSDK {what}{name}" if name != "SUCCESS" else ""))
        return cb

    # ---------------------------------------------------------------- worker thread (blocking MAVSDK calls)
    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            try:
                job()
            except Exception:  # noqa: BLE001 - a job reports through its Pending; never kill the worker
                pass

    def _submit(self, fn: Callable[[], None]) -> None:
        if not self._closed:
            self._jobs.put(fn)

    def _get_param(self, name: str) -> float:
        prm = self._plugins["param"]
        try:
            v = float(prm.get_param_float(name))
        except Exception as exc:  # noqa: BLE001
            if "WRONG_TYPE" not in str(getattr(exc, "result", exc)) and "WRONG_TYPE" not in repr(exc):
                raise
            v = float(prm.get_param_int(name))
        with self._lock:
            self.params[name] = v
        return v

    def _set_param(self, name: str, value: float) -> None:
        prm = self._plugins["param"]
        try:
            prm.set_param_float(name, float(value))
        except Exception as exc:  # noqa: BLE001
            if "WRONG_TYPE" not in str(getattr(exc, "result", exc)) and "WRONG_TYPE" not in repr(exc):
                raise
            prm.set_param_int(name, int(value))

    # ---------------------------------------------------------------- caller's thread
    def _attach(self) -> None:
        """Once MAVSDK found the autopilot: build the plugins and subscribe (caller's thread)."""
        if self._system is not None:
            return
        with self._lock:
            system = self._new_system
        if system is None:
            return
        pc = self._plugin_classes()
        self._system = system
        tel, md = pc["telemetry"](system), pc["direct"](system)
        self._plugins = {"telemetry": tel, "action": pc["action"](system), "param": pc["param"](system), "direct": md}
        self._offboard = self._make_offboard()
        tel.subscribe_attitude_quaternion(self._cb_quat)
        tel.subscribe_attitude_angular_velocity_body(self._cb_rates)
        tel.subscribe_position_velocity_ned(self._cb_posvel)
        if self.use_imu:
            tel.subscribe_imu(self._cb_imu)
        md.subscribe_message("HEARTBEAT", self._cb_heartbeat)

    def _plugin_classes(self) -> dict[str, Any]:
        """The MAVSDK plugin and value classes (a test injects fakes through plugin_classes)."""
        if self._classes is None:
            from mavsdk.plugins.action.action import Action  # noqa: PLC0415 - only with a real mavsdk
            from mavsdk.plugins.mavlink_direct.mavlink_direct import MavlinkDirect, MavlinkMessage
            from mavsdk.plugins.offboard.offboard import AttitudeRate, Offboard
            from mavsdk.plugins.param.param import Param
            from mavsdk.plugins.telemetry.telemetry import Telemetry
            self._classes = {"telemetry": Telemetry, "action": Action, "param": Param, "direct": MavlinkDirect,
                             "offboard": Offboard, "AttitudeRate": AttitudeRate, "MavlinkMessage": MavlinkMessage}
        return self._classes

    def _make_offboard(self):
        self._setpoint_set = False
        return self._plugin_classes()["offboard"](self._system)

    def _identify(self, now_s: float) -> None:
        with self._lock:
            hb, n_hb, n_rx = self._hb, self._hb_count, self._rx_count
            by_type = dict(self._by_type)
        if n_rx != self._seen_rx:
            self._seen_rx = n_rx
            self._last_rx_s = now_s
            self.stats.rx_messages = n_rx
            self.stats.by_type = by_type
        if hb is None or n_hb == self._seen_hb:
            return
        self._seen_hb = n_hb
        self._last_hb_s = now_s
        sysid, compid, ap_code, mav_type, base_mode, custom_mode = hb
        if self.info is None:
            ap = self._force_autopilot or {MAV_AUTOPILOT_PX4: "px4", MAV_AUTOPILOT_ARDUPILOTMEGA: "ardupilot"}.get(ap_code)
            if ap is None:
                return  # an autopilot we do not know how to fly
            self.info = VehicleInfo(ap, sysid, compid, mav_type)
            self.request_param(HOVER_PARAM[ap], now_s)
            self._set_interval(0, self.heartbeat_hz)  # HEARTBEAT faster: a pilot's switch seen sooner
        self._base_mode = base_mode
        self._mode_name = px4_mode_name(custom_mode) if self.info.autopilot == "px4" else \
            AP_COPTER_MODES.get(custom_mode, f"MODE{custom_mode}")

    def _apply_results(self, now_s: float) -> None:
        while self._results:
            pend, result, msg = self._results.popleft()
            if not pend.done:
                pend.result = result
                if msg:
                    pend.message = msg

    def _command(self, command: int, params: tuple[float, ...], pend: Pending | None) -> None:
        """COMMAND_LONG through MavlinkDirect (its ack's result is the MAV_RESULT)."""
        MavlinkMessage = self._plugin_classes()["MavlinkMessage"]  # noqa: N806
        p = list(params) + [0.0] * (7 - len(params))
        fields = {"target_system": self.info.system_id if self.info else 1,
                  "target_component": self.info.component_id if self.info else 1,
                  "command": command, "confirmation": 0, **{f"param{i + 1}": float(v) for i, v in enumerate(p)}}
        msg = MavlinkMessage("COMMAND_LONG", 0, 0, fields["target_system"], fields["target_component"], json.dumps(fields))

        def cb(result, ack, *_):
            if pend is None:
                return
            if getattr(result, "name", "") != "SUCCESS":
                self._results.append((pend, mav_result(result), f"MAVSDK {getattr(result, 'name', result)}"))
                return
            try:
                r = int(json.loads(ack.fields_json)["result"])
            except Exception:  # noqa: BLE001
                r = RESULT_FAILED
            self._results.append((pend, r, ""))
        self._plugins["direct"].send_command_async(msg, cb)

    def _set_interval(self, msg_id: int, hz: float) -> None:
        try:
            self._command(511, (float(msg_id), 1e6 / hz, 0.0), None)
        except Exception:  # noqa: BLE001
            pass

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
    def pos_ned_m(self) -> tuple[float, float, float] | None:
        with self._lock:
            pv = self._pv
        return pv[0] if pv is not None else None

    @property
    def hover_thrust_norm(self) -> float | None:
        if self.info is None:
            return None
        with self._lock:
            v = self.params.get(HOVER_PARAM[self.info.autopilot])
        return v if v is not None and math.isfinite(v) and 0.05 <= v <= 0.95 else None

    def mode_is(self, generic: str) -> bool:
        if self.info is None or self._mode_name is None:
            return False
        names = (PX4_GENERIC_NAMES if self.info.autopilot == "px4" else MAVSDK_AP_GENERIC_NAMES).get(generic, set())
        return self._mode_name in names

    # ---------------------------------------------------------------- output
    def send_setpoint(self, cmd: Command, now_s: float) -> bool:
        """Offboard.set_attitude_rate in deg/s (converted here from rad/s FRD) + thrust 0..1.
        False, and nothing sent, for a non-finite or out-of-range command or no vehicle."""
        try:
            v = rate_command_deg_s(cmd)
            if v is None or self._offboard is None:
                self.stats.setpoints_refused += 1
                return False
            self._offboard.set_attitude_rate(self._plugin_classes()["AttitudeRate"](v[0], v[1], v[2], v[3]))
        except Exception:  # noqa: BLE001 - e.g. OffboardError(CONNECTION_ERROR): per tick, never raise
            self.stats.setpoints_refused += 1
            return False
        self._setpoint_set = True
        self._last_sp_s = now_s
        self.stats.setpoints_sent += 1
        return True

    def _pending(self, what: str, now_s: float, timeout_s: float = 3.0) -> Pending:
        pend = Pending(what, now_s, timeout_s)
        self._pendings.append(pend)
        del self._pendings[:-64]
        return pend

    def _refused(self, what: str, now_s: float, result: int, message: str) -> Pending:
        return Pending(what, now_s, 0.0, result, message)

    def set_mode(self, generic: str, now_s: float) -> Pending:
        what = f"mode {generic}"
        if self.info is None or self._system is None:
            return self._refused(what, now_s, RESULT_TIMEOUT, "no vehicle identified")
        try:
            pend = self._pending(what, now_s)
            act = self._plugins["action"]
            if generic == "offboard":
                if not self._setpoint_set:
                    pend.result, pend.message = RESULT_TEMPORARILY_REJECTED, "no setpoint yet (MAVSDK needs one before start())"
                    return pend
                self._offboard.start_async(self._resolver(pend, "offboard start: "))
            elif generic in ("hold", "takeoff") and self.info.autopilot == "ardupilot":
                # Action.hold is BRAKE on ArduCopter and Action has no GUIDED: DO_SET_MODE
                self._command(176, (1.0, float(AP_LOITER if generic == "hold" else AP_GUIDED)), pend)
            elif generic in ("hold", "takeoff"):
                act.hold_async(self._resolver(pend, "hold: "))  # PX4 AUTO.LOITER
            elif generic == "land":
                act.land_async(self._resolver(pend, "land: "))
            elif generic == "rtl":
                act.return_to_launch_async(self._resolver(pend, "rtl: "))
            else:
                pend.result, pend.message = RESULT_UNSUPPORTED, f"unknown generic mode {generic!r}"
            return pend
        except Exception as exc:  # noqa: BLE001
            return self._refused(what, now_s, RESULT_FAILED, f"{type(exc).__name__}: {exc}")

    def arm(self, arm: bool, now_s: float) -> Pending:
        what = "arm" if arm else "disarm"
        if self._system is None:
            return self._refused(what, now_s, RESULT_TIMEOUT, "no vehicle identified")
        try:
            pend = self._pending(what, now_s)
            act = self._plugins["action"]
            (act.arm_async if arm else act.disarm_async)(self._resolver(pend))
            return pend
        except Exception as exc:  # noqa: BLE001
            return self._refused(what, now_s, RESULT_FAILED, f"{type(exc).__name__}: {exc}")

    def takeoff(self, alt_m: float, now_s: float) -> Pending:
        """Action.set_takeoff_altitude then Action.takeoff (worker thread: both block)."""
        what = f"takeoff to {alt_m:g} m"
        if self._system is None:
            return self._refused(what, now_s, RESULT_TIMEOUT, "no vehicle identified")
        pend = self._pending(what, now_s, 5.0)
        act = self._plugins["action"]

        def job() -> None:
            try:
                act.set_takeoff_altitude(float(alt_m))
                act.takeoff()
                self._results.append((pend, RESULT_ACCEPTED, ""))
            except Exception as exc:  # noqa: BLE001
                self._results.append((pend, mav_result(getattr(exc, "result", "FAILED")), f"MAVSDK {exc}"))
        self._submit(job)
        return pend

    def request_param(self, name: str, now_s: float) -> None:
        if self._system is None:
            return

        def job() -> None:
            try:
                self._get_param(name)
            except Exception:  # noqa: BLE001 - the runtime asks again
                pass
        self._submit(job)

    def request_telemetry(self, rate_hz: float, now_s: float) -> None:
        if self._system is None:
            return
        try:
            tel = self._plugins["telemetry"]
            ignore = lambda *a: None  # noqa: E731
            tel.set_rate_attitude_quaternion_async(float(rate_hz), ignore)
            tel.set_rate_position_velocity_ned_async(float(min(rate_hz, 50.0)), ignore)
            if self.use_imu:
                tel.set_rate_imu_async(float(min(rate_hz, 100.0)), ignore)
            self._set_interval(0, self.heartbeat_hz)
        except Exception:  # noqa: BLE001
            pass

    def restore_params(self, now_s: float) -> list[str]:
        """Set back what prepare_offboard changed (see VehicleLink.restore_params), on the
        param worker."""
        items = list(self.changed_params.items())
        self.changed_params.clear()

        def job() -> None:
            for name, value in items:
                try:
                    self._set_param(name, value)
                except Exception:  # noqa: BLE001
                    pass
        try:
            if items:
                self._submit(job)
        except Exception:  # noqa: BLE001
            return []
        return [n for n, _ in items]

    def prepare_offboard(self, now_s: float) -> Pending:
        """As PymavlinkLink.prepare_offboard: offboard-loss timeout cut to offboard_loss_timeout_s
        (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT) and ArduPilot GUID_OPTIONS bit 3 set; each
        parameter read, fixed if needed and read back. ACCEPTED once all are right."""
        if self.info is None or self._system is None:
            return self._refused("prepare offboard", now_s, RESULT_TIMEOUT, "no vehicle identified")
        checks = offboard_param_checks(self.info.autopilot, self.offboard_loss_timeout_s)
        pend = self._pending("prepare offboard (" + ", ".join(checks) + ")", now_s, 6.0)
        self._prep = pend

        def job() -> None:
            good = {}
            try:
                for name, (ok, fix) in checks.items():
                    v = self._get_param(name)
                    if not ok(v):
                        self.changed_params.setdefault(name, v)  # restored at the end
                        self._set_param(name, fix(v))
                        v = self._get_param(name)
                    if not ok(v):
                        self._results.append((pend, RESULT_FAILED, f"{name} is {v:g} after setting it"))
                        return
                    good[name] = v
                self._results.append((pend, RESULT_ACCEPTED, ", ".join(f"{k}={v:g}" for k, v in good.items())))
            except Exception as exc:  # noqa: BLE001
                self._results.append((pend, RESULT_FAILED, f"MAVSDK {exc}"))
        self._submit(job)
        return pend

    # ---------------------------------------------------------------- periodic
    def service(self, now_s: float) -> None:
        """Attach, resolve answers, time out requests, stop MAVSDK's re-send. Never raises."""
        try:
            self._raw_tick(now_s)
            self._attach()
            self._identify(now_s)
            self._apply_results(now_s)
            for pend in self._pendings:
                if not pend.done and now_s - pend.sent_s > pend.timeout_s:
                    pend.result, pend.message = RESULT_TIMEOUT, "no answer through MAVSDK"
            if self._setpoint_set and self._last_sp_s is not None and now_s - self._last_sp_s > self.resend_stop_s:
                # we stopped streaming: MAVSDK must not keep flying our last rates at 20 Hz
                old, self._offboard = self._offboard, self._make_offboard()
                old.destroy()
        except Exception:  # noqa: BLE001 - per tick
            pass

    # ---------------------------------------------------------------- input
    def poll(self, now_s: float) -> list[Observation]:
        """The newest complete sample since the last poll (attitude + rates + velocity)."""
        try:
            self._raw_tick(now_s)
            self._attach()
            self._identify(now_s)
            self._apply_results(now_s)
            with self._lock:
                q, w, pv, imu = self._q, self._w, self._pv, self._imu
            if q is None or w is None or pv is None:
                return []
            t_s = q[0]
            if self._last_q_t is not None and t_s <= self._last_q_t and t_s > self._last_q_t - 5.0:
                return []  # nothing new (or reordered); a jump back by > 5 s is a reboot
            self._last_q_t = t_s
            if abs(q[2] - pv[2]) > self.vel_max_age_s or abs(q[2] - w[1]) > self.vel_max_age_s:
                return []  # velocity or rates stopped: no observation (the watchdog fires)
            acc = imu[0] if imu is not None and abs(q[2] - imu[1]) <= self.vel_max_age_s else None
            obs = Observation(t_s, tuple(float(x) for x in q[1]), tuple(float(x) for x in w[0]),
                              tuple(float(x) for x in pv[1]), pos_ned_m=tuple(float(x) for x in pv[0]),
                              accel_frd_m_s2=tuple(float(x) for x in acc) if acc is not None else None)
            problem = observation_problem(obs)
            if problem is not None:
                self.stats.samples_dropped += 1
                self.last_drop_reason = problem
                return []
            self.stats.samples += 1
            return [obs]
        except Exception:  # noqa: BLE001 - per tick
            self.stats.rx_bad += 1
            return []

    def wait_readable(self, timeout_s: float) -> None:
        """Sleep until MAVSDK delivered an attitude sample or timeout_s (the real-time driver's
        sleep). A transport read on the caller's thread is read every ~1 ms meanwhile."""
        timeout_s = max(0.0, min(timeout_s, 0.05))
        if self.transport is not None and not self._rx_threaded and not self._closed:
            end = time.monotonic() + timeout_s
            while True:
                self._pump_rx()
                left = end - time.monotonic()
                if self._sample_event.wait(max(0.0, min(left, 0.001))) or left <= 0:
                    break
        else:
            self._sample_event.wait(timeout_s)
        self._sample_event.clear()

    def close(self) -> None:
        if self._closed:
            return
        self._rx_stop.set()
        if self._rx_thread is not None:
            self._rx_thread.join(timeout=2.0)  # no pass_received_raw_bytes after destroy
        with self._tx_lock:
            self._closed = True  # MAVSDK's last sends go nowhere
        self._jobs.put(None)
        self._worker.join(timeout=5.0)  # a blocking Param call must not outlive the plugins
        try:
            self._drone.destroy()  # plugins first (their deinit stops the setpoint re-send)
        except Exception:  # noqa: BLE001
            pass
        if self.transport is not None:
            try:
                self.transport.close()
            except Exception:  # noqa: BLE001
                pass


def _load_mavsdk():
    try:
        import mavsdk  # noqa: PLC0415
    except ImportError as exc:
        raise LinkError(f"--link mavsdk needs the mavsdk package ({exc})") from None
    return mavsdk
