"""What MAVSDK's callbacks deliver (its thread), stored as tuples under one lock and read by the
caller's thread. Every callback stamps its arrival on the injected clock (the runtime's driving
clock); nothing else happens on MAVSDK's thread.

Vehicle time: the attitude quaternion and the IMU carry the autopilot's timestamp_us;
position_velocity_ned and the body rates carry none, so their vehicle time is estimated as
their arrival plus the newest quaternion's (vehicle - arrival) offset. Samples are then paired
on vehicle time by the shared SampleAssembler, as PymavlinkLink pairs them.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable

HB = tuple[int, int, int, int, int, int]  # (sysid, compid, autopilot, type, base_mode, custom_mode)


class TelemetryCache:
    def __init__(self, clock: Callable[[], float]):
        self.clock = clock
        self.lock = threading.Lock()
        self.sample_event = threading.Event()
        self.q: tuple | None = None          # (t_s vehicle, (w, x, y, z), t_host)
        self.w: tuple | None = None          # ((p, q, r) rad/s FRD, t_host)
        self.pv: tuple | None = None         # ((n, e, d) m, (vn, ve, vd) m/s, t_host)
        self.imu: tuple | None = None        # ((ax, ay, az) m/s^2 FRD, t_s vehicle, t_host)
        self.hbs: list[HB] = []              # heartbeats since the caller last took them
        self.rx_count = 0
        self.bad = 0
        self.by_type: dict[str, int] = {}
        self.system = None                   # MAVSDK's System once found

    def _rx(self, kind: str) -> None:  # under lock
        self.rx_count += 1
        self.by_type[kind] = self.by_type.get(kind, 0) + 1

    # ------------------------------------------------------------------ MAVSDK's thread
    def on_system(self, system) -> None:
        with self.lock:
            self.system = system

    def on_quat(self, q, _ud=None) -> None:
        t = self.clock()
        with self.lock:
            self.q = (q.timestamp_us * 1e-6, (q.w, q.x, q.y, q.z), t)
            self._rx("ATTITUDE_QUATERNION")
        self.sample_event.set()

    def on_rates(self, w, _ud=None) -> None:
        t = self.clock()
        with self.lock:
            self.w = ((w.roll_rad_s, w.pitch_rad_s, w.yaw_rad_s), t)
            self._rx("ANGULAR_VELOCITY_BODY")

    def on_posvel(self, pv, _ud=None) -> None:
        t = self.clock()
        p, v = pv.position, pv.velocity
        with self.lock:
            self.pv = ((p.north_m, p.east_m, p.down_m), (v.north_m_s, v.east_m_s, v.down_m_s), t)
            self._rx("LOCAL_POSITION_NED")

    def on_imu(self, imu, _ud=None) -> None:
        t = self.clock()
        a = imu.acceleration_frd
        ts = getattr(imu, "timestamp_us", 0) * 1e-6
        with self.lock:
            self.imu = ((a.forward_m_s2, a.right_m_s2, a.down_m_s2), ts, t)
            self._rx("IMU")

    def on_heartbeat(self, msg, _ud=None) -> None:
        try:
            f = json.loads(msg.fields_json)
            hb = (int(msg.system_id), int(msg.component_id), int(f["autopilot"]), int(f["type"]),
                  int(f["base_mode"]), int(f["custom_mode"]))
        except Exception:  # noqa: BLE001 - a malformed message is dropped, never raised
            with self.lock:
                self.bad += 1
            return
        with self.lock:
            self.hbs.append(hb)
            del self.hbs[:-16]
            self._rx("HEARTBEAT")

    # ------------------------------------------------------------------ caller's thread
    def take(self):
        """(q, w, pv, imu, heartbeats, rx_count, by_type) as of now; heartbeats are consumed."""
        with self.lock:
            hbs, self.hbs = self.hbs, []
            return self.q, self.w, self.pv, self.imu, hbs, self.rx_count, dict(self.by_type)
