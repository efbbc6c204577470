"""The simulated vehicle over MAVLink: lockstep in-memory (`SimVehicle`) and loopback sockets.

Lockstep contract (stable; the link layer builds on it, see sitl/README.md):

    sim = SimVehicle(autopilot="px4" | "ardupilot", seed=0, start_pos_ned_m=(1.5, -1.0, 0.0),
                     hover_error=0.0, **overrides)
    sim.receive(data: bytes) -> None   # MAVLink v1/v2 bytes, any fragmentation, garbage dropped
    sim.advance(dt_s: float) -> bytes  # step 1 kHz physics + autopilot by dt_s, return emitted bytes
    sim.t_s, sim.truth, sim.crashed, sim.landed, sim.mode_name, sim.armed, sim.events
    sim.pilot_set_mode("POSCTL")      # RC stand-in

Messages are built only when a stream is due (never at 1 kHz). Replies to `receive` (ACKs,
PARAM_VALUE, ...) are returned by the next `advance`. Sockets: `UdpServer` (PX4 layout: from
UDP 14580 to 127.0.0.1:14540) and `TcpServer` (ArduPilot layout: TCP 127.0.0.1:5760), both
real-time threads around one SimVehicle, started by `serve(...)`.
"""

from __future__ import annotations

import math
import random
import select
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.types import Quat, Vec3
from sitl import autopilot as apm
from sitl.flavours import flavour
from sitl.vehicle import PHYSICS_DT_S, Vehicle

PHYSICS_DT_US = int(round(PHYSICS_DT_S * 1e6))
AP_TICK_US = 10_000          # the autopilot's own logic and position control run at 100 Hz

# message name -> default interval (us) on each flavour's link; HEARTBEAT always 1 Hz
DEFAULT_RATES_US: dict[str, dict[str, int]] = {
    "px4": {  # PX4 "onboard" MAVLink mode (the 14540 link)
        "HEARTBEAT": 1_000_000, "ATTITUDE": 10_000, "ATTITUDE_QUATERNION": 20_000,
        "HIGHRES_IMU": 20_000, "LOCAL_POSITION_NED": 33_333, "ODOMETRY": 33_333,
        "SYS_STATUS": 200_000, "EXTENDED_SYS_STATE": 200_000, "GLOBAL_POSITION_INT": 20_000,
        "HOME_POSITION": 2_000_000,
    },
    "ardupilot": {"HEARTBEAT": 1_000_000},
}
STREAMABLE = ("HEARTBEAT", "ATTITUDE", "ATTITUDE_QUATERNION", "HIGHRES_IMU", "LOCAL_POSITION_NED",
              "ODOMETRY", "SYS_STATUS", "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "HOME_POSITION",
              "ATTITUDE_TARGET")
MSG_ID = {n: getattr(mavlink, f"MAVLINK_MSG_ID_{n}") for n in STREAMABLE}
MSG_ID["AUTOPILOT_VERSION"] = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
ID_MSG = {v: k for k, v in MSG_ID.items()}


@dataclass(frozen=True, slots=True)
class Truth:
    """Ground truth (not what telemetry says): NED position (m), NED velocity (m/s),
    attitude body FRD -> NED (w, x, y, z), body rates FRD (rad/s)."""

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: Quat
    rate_frd_rad_s: Vec3


class SimVehicle:
    """Vehicle + emulated autopilot + MAVLink endpoint, stepped in lockstep by `advance`.

    overrides: fields of `sitl.vehicle.VehicleParams` (e.g. gust_std_m_s=0.5,
    gyro_noise_std_rad_s=(0, 0, 0)); `params={...}` sets autopilot parameters at boot;
    `system_id` (default 1). Unknown names raise ValueError.
    """

    def __init__(self, autopilot: str = "px4", seed: int = 0,
                 start_pos_ned_m: Vec3 = (1.5, -1.0, 0.0), hover_error: float = 0.0,
                 params: dict[str, float] | None = None, system_id: int = 1,
                 **overrides: Any):
        fl = flavour(autopilot)
        if not math.isfinite(hover_error) or hover_error <= -0.5 or hover_error >= 1.0:
            raise ValueError(f"hover_error must be in (-0.5, 1.0), got {hover_error!r}")
        self.autopilot = autopilot
        self.seed = seed
        vp = fl.vehicle.with_overrides(**overrides)
        rng = random.Random(seed)
        self.vehicle = Vehicle(vp, seed=rng.randrange(1 << 30), pos_ned_m=tuple(start_pos_ned_m),
                               hover_error=hover_error)
        self._noise = random.Random(rng.randrange(1 << 30))
        self.ap = apm.make_autopilot(autopilot, self.vehicle, random.Random(rng.randrange(1 << 30)),
                                     system_id, params)
        self._mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=1)
        self._mav.robust_parsing = True
        self._rx = mavlink.MAVLink(None, srcSystem=0, srcComponent=0)
        self._rx.robust_parsing = True
        self._out = bytearray()
        self._t_us = 0
        self._target_us = 0
        self._next_tick_us = AP_TICK_US
        self.rx_count = 0
        self.rx_dropped = 0
        self.tx_count = 0
        self._rates_us: dict[str, int] = dict(DEFAULT_RATES_US[autopilot])
        self._next_us: dict[str, int] = {}
        self._reschedule()
        self._gyro_sd = vp.gyro_noise_std_rad_s
        self._acc_sd = vp.accel_noise_std_m_s2
        self._builders = {
            "HEARTBEAT": self._heartbeat, "ATTITUDE": self._attitude,
            "ATTITUDE_QUATERNION": self._attitude_quaternion, "HIGHRES_IMU": self._highres_imu,
            "LOCAL_POSITION_NED": self._local_position, "ODOMETRY": self._odometry,
            "SYS_STATUS": self._sys_status, "EXTENDED_SYS_STATE": self._extended_sys_state,
            "GLOBAL_POSITION_INT": self._global_position, "HOME_POSITION": self._home_position,
            "ATTITUDE_TARGET": self._attitude_target, "AUTOPILOT_VERSION": self._autopilot_version,
        }

    # --- public state -----------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated time since boot (s)."""
        return self._t_us * 1e-6

    @property
    def truth(self) -> Truth:
        b = self.vehicle.body
        return Truth(b.pos_ned_m, b.vel_ned_m_s, b.q_wxyz, b.rate_frd_rad_s)

    @property
    def crashed(self) -> bool:
        return self.vehicle.crashed

    @property
    def landed(self) -> bool:
        return self.vehicle.on_ground

    @property
    def mode_name(self) -> str:
        return self.ap.mode

    @property
    def armed(self) -> bool:
        return self.ap.armed

    @property
    def events(self) -> list[tuple[float, str]]:
        return self.ap.events

    @property
    def params(self) -> dict[str, float]:
        """Current autopilot parameters (name -> value)."""
        return {k: p.value for k, p in self.ap.params.items()}

    def pilot_set_mode(self, name: str) -> None:
        """RC stand-in: flip the mode switch, e.g. 'POSCTL', 'LOITER', 'ALT_HOLD'."""
        self.ap.t_s = self.t_s
        self.ap.pilot_set_mode(name)
        self._flush_outbox()

    # --- input ------------------------------------------------------------------------------
    def receive(self, data: bytes) -> None:
        """Feed MAVLink bytes from a client; handled now, replies returned by the next advance."""
        try:
            msgs = self._rx.parse_buffer(bytes(data))
        except Exception:  # pymavlink raises on some malformed frames even when robust
            self.rx_dropped += 1
            self._rx = mavlink.MAVLink(None, srcSystem=0, srcComponent=0)
            self._rx.robust_parsing = True
            return
        if not msgs:
            return
        self.ap.t_s = self.t_s
        for m in msgs:
            try:
                self._handle(m)
            except Exception:  # hostile content must never stop the vehicle
                self.rx_dropped += 1
        self._flush_outbox()

    def _handle(self, m: Any) -> None:
        mtype = m.get_type()
        if mtype == "BAD_DATA" or mtype.startswith("UNKNOWN"):
            self.rx_dropped += 1
            return
        self.rx_count += 1
        tsys = getattr(m, "target_system", None)
        if tsys not in (None, 0, self.ap.sysid):
            return
        ap = self.ap
        if mtype == "SET_ATTITUDE_TARGET":
            ap.handle_attitude_target(m)
        elif mtype == "COMMAND_LONG":
            p = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
            self._command(m.command, p, m)
        elif mtype == "COMMAND_INT":
            p = [m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z]
            self._command(m.command, p, m)
        elif mtype in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            ap.handle_param(m, mtype)
        elif mtype == "SET_MODE":
            mode = ap.mode_from_custom(m.custom_mode & 0xFFFF if ap.flavour == "ardupilot"
                                       else (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF)
            if mode is None:
                ap.ack(mavlink.MAVLINK_MSG_ID_SET_MODE, apm.MAV_RESULT_FAILED, m)
            else:
                ap.request_mode(mode, mavlink.MAVLINK_MSG_ID_SET_MODE, m)
        elif mtype == "REQUEST_DATA_STREAM":
            pass  # deprecated; ArduPilot would map it onto its stream groups
        # HEARTBEAT, TIMESYNC and everything else: accepted and ignored

    def _command(self, command: int, p: list[float], m: Any) -> None:
        ap = self.ap
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not apm._finite(p[0], p[1]) or int(p[0]) not in ID_MSG or ID_MSG[int(p[0])] == "AUTOPILOT_VERSION":
                ap.ack(command, apm.MAV_RESULT_DENIED, m)
                return
            if ap.flavour == "ardupilot" and p[2] != 0.0:
                ap.ack(command, apm.MAV_RESULT_DENIED, m)  # ArduPilot: param3 (response target) must be 0
                return
            name = ID_MSG[int(p[0])]
            iv = p[1]
            if iv == 0:
                us = DEFAULT_RATES_US[ap.flavour].get(name, 0)
            elif iv < 0:
                us = 0
            else:
                # ArduPilot caps at its loop rate (~400 Hz); PX4 at its link rate budget
                us = max(int(iv), 2500)
            self._rates_us[name] = us
            self._reschedule(name)
            ap.ack(command, apm.MAV_RESULT_ACCEPTED, m)
        elif command in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            mid = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION if command != mavlink.MAV_CMD_REQUEST_MESSAGE \
                else (int(p[0]) if apm._finite(p[0]) else -1)
            if mid not in ID_MSG:
                ap.ack(command, apm.MAV_RESULT_DENIED, m)
                return
            ap.ack(command, apm.MAV_RESULT_ACCEPTED, m)
            self._emit(self._builders[ID_MSG[mid]]())
        else:
            ap.handle_command(command, p, m)

    # --- time -------------------------------------------------------------------------------
    def advance(self, dt_s: float) -> bytes:
        """Step physics (1 kHz) and the autopilot (100 Hz) by dt_s; return the bytes emitted."""
        if dt_s > 0.0 and math.isfinite(dt_s):
            self._target_us += int(round(dt_s * 1e6))
        veh = self.vehicle
        ap = self.ap
        step = veh.step
        nxt = self._next_any
        while self._t_us + PHYSICS_DT_US <= self._target_us:
            step()
            self._t_us += PHYSICS_DT_US
            t = self._t_us
            if t >= self._next_tick_us:
                self._next_tick_us += AP_TICK_US
                ap.t_s = t * 1e-6
                veh.update_env(AP_TICK_US * 1e-6)
                ap.tick(AP_TICK_US * 1e-6)
                if ap.outbox:
                    self._flush_outbox()
            if t >= nxt:
                self._send_due(t)
                nxt = self._next_any
        out = bytes(self._out)
        self._out.clear()
        return out

    # --- streams ----------------------------------------------------------------------------
    def _reschedule(self, name: str | None = None) -> None:
        t = self._t_us
        for n, iv in self._rates_us.items():
            if name is not None and n != name:
                continue
            if iv > 0:
                self._next_us[n] = t + (iv if name is not None else (iv if n != "HEARTBEAT" else 0))
            else:
                self._next_us.pop(n, None)
        self._next_any = min(self._next_us.values()) if self._next_us else 1 << 62

    def _send_due(self, t: int) -> None:
        for n, due in list(self._next_us.items()):
            if t >= due:
                iv = self._rates_us[n]
                nd = due + iv
                if nd <= t:      # never burst to catch up
                    nd = t + iv
                self._next_us[n] = nd
                self._emit(self._builders[n]())
        self._next_any = min(self._next_us.values()) if self._next_us else 1 << 62

    def _emit(self, msg: Any) -> None:
        self._out += msg.pack(self._mav)
        self.tx_count += 1

    def _flush_outbox(self) -> None:
        box = self.ap.outbox
        for m in box:
            self._emit(m)
        box.clear()

    # --- message builders (units per MAVLink) ------------------------------------------------
    def _ms(self) -> int:
        return (self._t_us // 1000) & 0xFFFFFFFF

    def _gyro(self) -> tuple[float, float, float]:
        x = self.vehicle.body.x
        sd = self._gyro_sd
        g = self._noise.gauss
        return (x[10] + (g(0.0, sd[0]) if sd[0] else 0.0), x[11] + (g(0.0, sd[1]) if sd[1] else 0.0),
                x[12] + (g(0.0, sd[2]) if sd[2] else 0.0))

    def _heartbeat(self) -> Any:
        ap = self.ap
        status = mavlink.MAV_STATE_ACTIVE if ap.armed else mavlink.MAV_STATE_STANDBY
        if self.vehicle.crashed:
            status = mavlink.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, ap.MAV_AUTOPILOT,
                                                 ap.base_mode(), ap.custom_mode(), status, 3)

    def _attitude(self) -> Any:
        x = self.vehicle.body.x
        w, qx, qy, qz = x[6], x[7], x[8], x[9]
        roll = math.atan2(2.0 * (w * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * qy - qz * qx))))
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        p, q, r = self._gyro()
        return mavlink.MAVLink_attitude_message(self._ms(), roll, pitch, yaw, p, q, r)

    def _attitude_quaternion(self) -> Any:
        x = self.vehicle.body.x
        p, q, r = self._gyro()
        return mavlink.MAVLink_attitude_quaternion_message(self._ms(), x[6], x[7], x[8], x[9], p, q, r,
                                                           (0.0, 0.0, 0.0, 0.0))

    def _highres_imu(self) -> Any:
        f = self.vehicle.last_specific_force_frd
        sd = self._acc_sd
        g = self._noise.gauss
        p, q, r = self._gyro()
        alt = apm.HOME_ALT_AMSL_M - self.vehicle.body.x[2]
        return mavlink.MAVLink_highres_imu_message(
            self._t_us, f[0] + g(0.0, sd[0]), f[1] + g(0.0, sd[1]), f[2] + g(0.0, sd[2]), p, q, r,
            0.21, 0.01, 0.42, 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588, 0.0, alt, 20.0,
            0x1FFF, 0)

    def _est(self) -> tuple[float, float, float]:
        x = self.vehicle.body.x
        w = self.ap.wander
        return (x[0] + w[0], x[1] + w[1], x[2] + w[2])

    def _local_position(self) -> Any:
        x = self.vehicle.body.x
        pn, pe, pd = self._est()
        return mavlink.MAVLink_local_position_ned_message(self._ms(), pn, pe, pd, x[3], x[4], x[5])

    def _odometry(self) -> Any:
        x = self.vehicle.body.x
        pn, pe, pd = self._est()
        w, qx, qy, qz = x[6], x[7], x[8], x[9]
        vn, ve, vd = x[3], x[4], x[5]
        # velocity in the child frame (body FRD): R^T v
        bx = (1 - 2 * (qy * qy + qz * qz)) * vn + 2 * (qx * qy + w * qz) * ve + 2 * (qx * qz - w * qy) * vd
        by = 2 * (qx * qy - w * qz) * vn + (1 - 2 * (qx * qx + qz * qz)) * ve + 2 * (qy * qz + w * qx) * vd
        bz = 2 * (qx * qz + w * qy) * vn + 2 * (qy * qz - w * qx) * ve + (1 - 2 * (qx * qx + qy * qy)) * vd
        p, q, r = self._gyro()
        nan21 = [math.nan] * 21
        return mavlink.MAVLink_odometry_message(
            self._t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, pn, pe, pd,
            (w, qx, qy, qz), bx, by, bz, p, q, r, nan21, nan21, 0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)

    def _sys_status(self) -> Any:
        s = 0x0020_FC2F
        return mavlink.MAVLink_sys_status_message(s, s, s, 250, 16200, 1000, 90, 0, 0, 0, 0, 0, 0)

    def _extended_sys_state(self) -> Any:
        return mavlink.MAVLink_extended_sys_state_message(0, self.ap.landed_state)

    def _latlon(self, pn: float, pe: float) -> tuple[int, int]:
        lat = apm.HOME_LAT_DEG + math.degrees(pn / 6378137.0)
        lon = apm.HOME_LON_DEG + math.degrees(pe / (6378137.0 * math.cos(math.radians(apm.HOME_LAT_DEG))))
        return int(lat * 1e7), int(lon * 1e7)

    def _global_position(self) -> Any:
        x = self.vehicle.body.x
        pn, pe, pd = self._est()
        lat, lon = self._latlon(pn, pe)
        hdg = math.degrees(math.atan2(2.0 * (x[6] * x[9] + x[7] * x[8]), 1.0 - 2.0 * (x[8] ** 2 + x[9] ** 2)))
        rel = self.ap.home_ned[2] - pd
        return mavlink.MAVLink_global_position_int_message(
            self._ms(), lat, lon, int((apm.HOME_ALT_AMSL_M - pd) * 1000), int(rel * 1000),
            int(x[3] * 100), int(x[4] * 100), int(x[5] * 100), int((hdg % 360.0) * 100))

    def _home_position(self) -> Any:
        h = self.ap.home_ned
        lat, lon = self._latlon(h[0], h[1])
        return mavlink.MAVLink_home_position_message(lat, lon, int((apm.HOME_ALT_AMSL_M - h[2]) * 1000),
                                                     h[0], h[1], h[2], (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                                                     self._t_us)

    def _attitude_target(self) -> Any:
        v = self.vehicle
        return mavlink.MAVLink_attitude_target_message(self._ms(), 0 if v.attitude_mode else 128,
                                                       v.q_target, *v.rate_ff, v.thrust_sp)

    def _autopilot_version(self) -> Any:
        caps = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT)
        if self.autopilot == "px4":
            caps |= mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            caps &= ~mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            sw = (1 << 24) | (18 << 16) | (0 << 8) | 255
        else:
            caps |= mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            sw = (4 << 24) | (7 << 16) | (0 << 8) | 0
        return mavlink.MAVLink_autopilot_version_message(caps, sw, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                         0, 0, 1000 + self.seed)


# ---------------------------------------------------------------------------------------------
# Real-time servers on loopback
# ---------------------------------------------------------------------------------------------
class _RealTime:
    """Advance a SimVehicle against the wall clock (times `speed`) in a background thread."""

    tick_s = 0.001

    def __init__(self, sim: SimVehicle, speed: float = 1.0):
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.sim = sim
        self.speed = speed
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.lock = threading.Lock()
        self.running_clock = True

    def start(self) -> "_RealTime":
        self._open()
        self._thread = threading.Thread(target=self._run, name=type(self).__name__, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._close()

    def __enter__(self) -> "_RealTime":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            self._poll(self.tick_s)
            now = time.monotonic()
            dt = min(0.05, now - last) * self.speed
            last = now
            if self.running_clock:
                with self.lock:
                    out = self.sim.advance(dt)
                if out:
                    self._send(out)

    def feed(self, data: bytes) -> None:
        with self.lock:
            self.sim.receive(data)

    # transport hooks
    def _open(self) -> None: ...
    def _close(self) -> None: ...
    def _poll(self, timeout_s: float) -> None: ...
    def _send(self, data: bytes) -> None: ...


class UdpServer(_RealTime):
    """PX4 layout: send from UDP local_port (14580) to remote (127.0.0.1:14540); replies go to
    the last sender, as PX4 switches its partner to whoever talks to it."""

    def __init__(self, sim: SimVehicle, local_port: int = 14580, remote_port: int = 14540,
                 host: str = "127.0.0.1", speed: float = 1.0):
        super().__init__(sim, speed)
        self.host, self.local_port = host, local_port
        self.remote = (host, remote_port)
        self.sock: socket.socket | None = None

    def _open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.local_port))
        s.setblocking(False)
        self.local_port = s.getsockname()[1]
        self.sock = s

    def _close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def _poll(self, timeout_s: float) -> None:
        s = self.sock
        r, _, _ = select.select([s], [], [], timeout_s)
        if not r:
            return
        for _ in range(256):
            try:
                data, addr = s.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:     # ICMP port unreachable bubbles up here on Linux
                return
            self.remote = addr
            self.feed(data)

    def _send(self, data: bytes) -> None:
        # one datagram per MAVLink packet would be closest to PX4; a few packets per
        # datagram is what pymavlink/MAVSDK parse just as well and costs fewer syscalls
        try:
            for i in range(0, len(data), 1200):
                self.sock.sendto(data[i:i + 1200], self.remote)
        except OSError:
            pass     # nobody listening yet


class TcpServer(_RealTime):
    """ArduPilot layout: serve TCP host:port (5760); the clock waits for the first client,
    as the ArduPilot SITL does; several clients share the same byte stream."""

    def __init__(self, sim: SimVehicle, port: int = 5760, host: str = "127.0.0.1",
                 speed: float = 1.0, wait_for_client: bool = True):
        super().__init__(sim, speed)
        self.host, self.port = host, port
        self.listener: socket.socket | None = None
        self.clients: list[socket.socket] = []
        self.running_clock = not wait_for_client

    def _open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.port))
        s.listen(4)
        s.setblocking(False)
        self.port = s.getsockname()[1]
        self.listener = s

    def _close(self) -> None:
        for c in self.clients:
            c.close()
        self.clients.clear()
        if self.listener is not None:
            self.listener.close()
            self.listener = None

    def _poll(self, timeout_s: float) -> None:
        socks = [self.listener, *self.clients]
        try:
            r, _, _ = select.select(socks, [], [], timeout_s)
        except (OSError, ValueError):
            return
        for s in r:
            if s is self.listener:
                try:
                    c, _ = s.accept()
                    c.setblocking(False)
                    c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    self.clients.append(c)
                    self.running_clock = True
                except OSError:
                    pass
                continue
            try:
                data = s.recv(65536)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                data = b""
            if not data:
                self._drop(s)
                continue
            self.feed(data)

    def _drop(self, c: socket.socket) -> None:
        try:
            c.close()
        finally:
            if c in self.clients:
                self.clients.remove(c)

    def _send(self, data: bytes) -> None:
        for c in list(self.clients):
            try:
                c.sendall(data)
            except (BlockingIOError, InterruptedError):
                pass       # a slow client loses bytes rather than stalling the vehicle
            except OSError:
                self._drop(c)


def serve(autopilot: str = "px4", port: int | None = None, remote_port: int | None = None,
          speed: float = 1.0, seed: int = 0, transport: str | None = None, **kw: Any) -> _RealTime:
    """Start a real-time server for a new SimVehicle and return it (call .stop() when done).

    PX4 defaults to UDP from 14580 to 127.0.0.1:14540 (port = the client's port, 14540);
    ArduPilot defaults to TCP 127.0.0.1:5760 (port = the listening port). `transport` 'udp' or
    'tcp' overrides the flavour's layout (UDP for ArduPilot sends to `port` from port + 40).
    """
    sim = SimVehicle(autopilot, seed=seed, **kw)
    tr = transport or ("udp" if autopilot == "px4" else "tcp")
    if tr == "udp":
        remote = port if port is not None else (remote_port or 14540)
        local = remote + 40 if port is not None else 14580
        return UdpServer(sim, local_port=local, remote_port=remote, speed=speed).start()
    if tr == "tcp":
        return TcpServer(sim, port=5760 if port is None else port, speed=speed).start()
    raise ValueError(f"unknown transport {transport!r}; choose 'udp' or 'tcp'")
