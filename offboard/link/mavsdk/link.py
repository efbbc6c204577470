"""MavsdkLink: the VehicleLink facade over the `mavsdk` package (native binding 4.x, no
mavsdk_server). Its parts: telemetry.py (callbacks), raw.py (bytes over our Transports),
commands.py (COMMAND_LONG and result callbacks), worker.py (blocking calls), convert.py
(units), logroute.py (MAVSDK's log). Which plugin does what, and MAVSDK's quirks handled
here (Offboard.start needs a setpoint first; its 20 Hz setpoint re-send is stopped when we
stop; Offboard.start is GUIDED on ArduPilot; no lockstep): offboard/link/README.md.
The injected `clock` stamps callbacks and recorder packets: pass the runtime's driving clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from offboard.dialect import (CMD_DO_SET_MODE, CMD_REQUEST_MESSAGE, CMD_SET_MESSAGE_INTERVAL, MSG_GPS_GLOBAL_ORIGIN,
                              MSG_HEARTBEAT, MSG_RC_CHANNELS)
from offboard.errors import LinkError
from offboard.link import identity
from offboard.link.assembly import SampleAssembler
from offboard.link.base import LinkStats, Pending, refused
from offboard.link.mavsdk import logroute
from offboard.link.mavsdk.commands import Commands
from offboard.link.mavsdk.convert import rate_command_deg_s, to_mavsdk_url
from offboard.link.mavsdk.extras import Extras
from offboard.link.mavsdk.plugins import attach, load_mavsdk, real_plugin_classes
from offboard.link.mavsdk.raw import RawBridge
from offboard.link.mavsdk.targets import position_target_message
from offboard.link.mavsdk.telemetry import TelemetryCache
from offboard.link.mavsdk.worker import ParamWorker
from offboard.link.requests import Requests
from offboard.link.results import Result
from offboard.link.transport import Transport
from offboard.types import Command, Observation

# vehicle mode names that also count as a generic mode through MAVSDK
MAVSDK_EXTRA_NAMES = {"ardupilot": {"offboard": frozenset({"GUIDED"})}}


class MavsdkLink(identity.IdentityViews):
    """VehicleLink over the mavsdk package.

    url: a Transport (raw mode: our I/O, bytes to on_rx / on_tx), or a MAVSDK / pymavlink-style
    connection URL (direct mode: MAVSDK's own socket, no raw bytes). vel_max_age_s: attitude is
    paired with position/velocity and rates within this of vehicle time. clock: the driving
    clock (s) that stamps MAVSDK's callbacks (the runtime passes its own). use_imu: attach the
    IMU's specific force. expected_sysid: refuse any other system. mavsdk_module /
    plugin_classes: injectable for tests. rx_thread: read the transport on a thread (default:
    when it has a file descriptor).
    """

    def __init__(self, url: "str | Transport", *, vel_max_age_s: float = 0.3, autopilot: str | None = None,
                 offboard_loss_timeout_s: float = 0.5, heartbeat_hz: float = 10.0, use_imu: bool = True,
                 resend_stop_s: float = 0.2, system_timeout_s: float = -1.0, mavsdk_module: Any = None,
                 plugin_classes: dict[str, Any] | None = None, expected_sysid: int | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 on_rx: Callable[[float, bytes], None] | None = None,
                 on_tx: Callable[[float, bytes], None] | None = None, rx_thread: bool | None = None):
        self.stats = LinkStats()
        self.ident = identity.Identity(self.stats, autopilot, expected_sysid)
        self.asm = SampleAssembler(self.stats, vel_max_age_s)
        self.clock = clock
        self.heartbeat_hz = heartbeat_hz
        self.offboard_loss_timeout_s = offboard_loss_timeout_s
        self.use_imu = use_imu
        self.resend_stop_s = resend_stop_s
        self.on_rx, self.on_tx = on_rx, on_tx   # raw mode only (direct mode has no bytes)
        self.params: dict[str, float] = {}
        self._classes = plugin_classes
        self._cache = TelemetryCache(clock)
        self._extras = Extras(clock)
        self._requests = Requests()
        self._cmd = Commands(self._requests, lambda: self._plugins, self._plugin_classes)
        self._worker = ParamWorker(self._requests, self._cache.lock, self.params)
        self._closed = False
        self._seen_rx = 0
        self._last_rx_s: float | None = None
        self._last_hb_s: float | None = None
        self._last_q_t: float | None = None
        self._system = None
        self._plugins: dict[str, Any] = {}
        self._offboard = None
        self._setpoint_set = False           # MAVSDK holds a setpoint (start() allowed)
        self._last_sp_s: float | None = None
        self._guided_is_ours = False         # ArduPilot GUIDED flying our rates (see mode_is)

        self.transport: Transport | None = None if isinstance(url, str) else url
        self._m = mavsdk_module if mavsdk_module is not None else load_mavsdk()
        logroute.route_mavsdk_log(self._m)
        self._drone = self._m.Mavsdk(self._m.Configuration.create_with_component_type(
            self._m.ComponentType.COMPANION_COMPUTER))
        self.url = "raw://" if self.transport is not None else to_mavsdk_url(url)
        if self.transport is not None:
            logroute.note_raw_added(clock)
        res = self._drone.add_any_connection(self.url)
        if getattr(res, "name", "SUCCESS") != "SUCCESS" and res != 0:
            self._worker.close()
            self._drone.destroy()
            raise LinkError(f"MAVSDK could not open {self.url}: {res}")
        self.raw: RawBridge | None = None
        if self.transport is not None:
            self.raw = RawBridge(self.transport, self._drone, clock, self, rx_thread, self._count_bad)
        self._wait_handle = self._drone.first_autopilot_async(system_timeout_s, self._cache.on_system)

    def _count_bad(self) -> None:
        self.stats.rx_bad += 1

    # ---------------------------------------------------------------- state views
    @property
    def rc_present(self) -> bool:
        return self._extras.rc_present

    @property
    def rc_input(self):
        return self._extras.rc_input

    @property
    def truth(self):
        """The newest simulator ground truth (TruthSample, local NED), None on a real vehicle."""
        return self._extras.truth.sample

    @property
    def changed_params(self) -> dict[str, float]:
        return self._worker.changed.snapshot()

    @property
    def pos_ned_m(self) -> tuple[float, float, float] | None:
        with self._cache.lock:
            pv = self._cache.pv
        return pv[0] if pv is not None else None

    @property
    def hover_thrust_norm(self) -> float | None:
        d = self.dialect
        if d is None:
            return None
        with self._cache.lock:
            v = self.params.get(d.hover_param)
        return d.hover_ok(v)

    def mode_is(self, generic: str) -> bool:
        """ArduPilot's GUIDED flying our rates (Offboard.start's mode) flies the last: "offboard", not "hold"."""
        d = self.dialect
        return d is not None and not (self._guided_is_ours and generic != "offboard") and \
            self.ident.mode_is(generic, MAVSDK_EXTRA_NAMES.get(d.name))

    # ---------------------------------------------------------------- output
    def send_setpoint(self, cmd: Command, now_s: float) -> bool:
        """Offboard.set_attitude_rate in deg/s (converted from rad/s FRD) + thrust 0..1.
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
        self._guided_is_ours = self._guided_is_ours or self.ident.mode_name == "GUIDED"
        self.stats.setpoints_sent += 1
        return True

    def send_position_target(self, sp, now_s: float) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED via MavlinkDirect (targets.py); False: not finite / no vehicle."""
        try:
            msg = position_target_message(self._plugin_classes(), self.info, sp, int(now_s * 1000.0))
            if msg is None or self._system is None:
                self.stats.setpoints_refused += 1
                return False
            self._plugins["direct"].send_message(msg)
        except Exception:  # noqa: BLE001 - per tick, never raise
            self.stats.setpoints_refused += 1
            return False
        self.stats.setpoints_sent += 1
        return True

    def _pending(self, what: str, now_s: float, timeout_s: float = 3.0) -> Pending:
        return self._requests.add(Pending(what, now_s, timeout_s), None, "no answer through MAVSDK")

    def _command(self, command: int, params: tuple[float, ...], pend: Pending | None) -> None:
        self._cmd.command(command, params, pend, self.info)

    def _set_interval(self, msg_id: int, hz: float) -> None:
        try:
            self._command(CMD_SET_MESSAGE_INTERVAL, (float(msg_id), 1e6 / hz, 0.0), None)
        except Exception:  # noqa: BLE001
            pass

    def set_mode(self, generic: str, now_s: float) -> Pending:
        what = f"mode {generic}"
        d = self.dialect
        if d is None or self._system is None:
            return refused(what, now_s, Result.NO_VEHICLE, "no vehicle identified")
        if generic not in d.modes:
            return refused(what, now_s, Result.UNSUPPORTED, f"no {d.label} mode for {generic!r}")
        try:
            pend = self._pending(what, now_s)
            act = self._plugins["action"]
            if generic == "offboard":
                if not self._setpoint_set:
                    pend.resolve(Result.TEMPORARILY_REJECTED, "no setpoint yet (MAVSDK needs one before start())")
                    return pend
                self._offboard.start_async(self._cmd.resolver(pend, "offboard start: "))
            elif d.name == "px4" and generic in ("hold", "takeoff"):
                act.hold_async(self._cmd.resolver(pend, "hold: "))  # PX4 AUTO.LOITER
            elif generic == "land":
                act.land_async(self._cmd.resolver(pend, "land: "))
            elif generic == "rtl":
                act.return_to_launch_async(self._cmd.resolver(pend, "rtl: "))
            else:
                # Action.hold is BRAKE on ArduCopter and Action has no GUIDED: DO_SET_MODE
                self._command(CMD_DO_SET_MODE, d.set_mode_params(generic), pend)
            return pend
        except Exception as exc:  # noqa: BLE001
            return refused(what, now_s, Result.FAILED, f"{type(exc).__name__}: {exc}")

    def arm(self, arm: bool, now_s: float) -> Pending:
        what = "arm" if arm else "disarm"
        if self._system is None:
            return refused(what, now_s, Result.NO_VEHICLE, "no vehicle identified")
        try:
            pend = self._pending(what, now_s)
            act = self._plugins["action"]
            (act.arm_async if arm else act.disarm_async)(self._cmd.resolver(pend))
            return pend
        except Exception as exc:  # noqa: BLE001
            return refused(what, now_s, Result.FAILED, f"{type(exc).__name__}: {exc}")

    def takeoff(self, alt_m: float, now_s: float) -> Pending:
        """Action.set_takeoff_altitude then Action.takeoff (worker thread: both block)."""
        what = f"takeoff to {alt_m:g} m"
        if self._system is None:
            return refused(what, now_s, Result.NO_VEHICLE, "no vehicle identified")
        pend = self._pending(what, now_s, 5.0)
        self._worker.takeoff(pend, self._plugins["action"], alt_m)
        return pend

    def request_param(self, name: str, now_s: float) -> None:
        if self._system is not None:
            self._worker.request(name)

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
            self._set_interval(MSG_HEARTBEAT, self.heartbeat_hz)
            d = self.dialect
            if d is not None:  # truth (a SITL answers) and whether a pilot's RC is there
                self._set_interval(d.truth_msg, min(rate_hz, 50.0))
                self._set_interval(MSG_RC_CHANNELS, 2.0)
                self._command(CMD_REQUEST_MESSAGE, (float(MSG_GPS_GLOBAL_ORIGIN),), None)
        except Exception:  # noqa: BLE001
            pass

    def restore_params(self, now_s: float) -> list[str]:
        """Set back what prepare_offboard changed (VehicleLink.restore_params), on the worker."""
        try:
            return self._worker.restore()
        except Exception:  # noqa: BLE001
            return []

    def prepare_offboard(self, now_s: float) -> Pending:
        """As PymavlinkLink.prepare_offboard: each of the dialect's checks read, fixed if needed
        and read back on the worker; ACCEPTED once all are right, FAILED naming the parameter."""
        d = self.dialect
        if d is None or self._system is None:
            return refused("prepare offboard", now_s, Result.NO_VEHICLE, "no vehicle identified")
        checks = d.offboard_param_checks(self.offboard_loss_timeout_s)
        pend = self._pending("prepare offboard (" + ", ".join(c.name for c in checks) + ")", now_s, 6.0)
        self._worker.prepare(pend, checks)
        return pend

    # ---------------------------------------------------------------- periodic
    def service(self, now_s: float) -> None:
        """Attach, resolve answers, time out requests, stop MAVSDK's re-send. Never raises."""
        try:
            self._tick(now_s)
            self._requests.expire(now_s)
            if self._setpoint_set and self._last_sp_s is not None and now_s - self._last_sp_s > self.resend_stop_s:
                # we stopped streaming: MAVSDK must not keep flying our last rates at 20 Hz
                old, self._offboard = self._offboard, self._make_offboard()
                old.destroy()
        except Exception:  # noqa: BLE001 - per tick
            pass

    def _tick(self, now_s: float) -> tuple | None:
        """Caller's thread, every poll / service: raw bytes, attach, heartbeats, answers."""
        if self.raw is not None:
            self.raw.tick()
        self._attach()
        snap = self._cache.take()
        q, w, pv, imu, hbs, n_rx, by_type = snap
        if n_rx != self._seen_rx:
            self._seen_rx = n_rx
            self._last_rx_s = now_s
            self.stats.rx_messages = n_rx
            self.stats.by_type = by_type
        for hb in hbs:
            found = self.ident.on_heartbeat(*hb)
            if found == identity.IGNORED:
                continue
            self._last_hb_s = now_s
            self._guided_is_ours = self._guided_is_ours and self.ident.mode_name == "GUIDED"  # afresh: holds
            if found == identity.NEW:
                self.request_param(self.dialect.hover_param, now_s)
                self._set_interval(MSG_HEARTBEAT, self.heartbeat_hz)  # HEARTBEAT faster: a pilot's switch seen sooner
        self._requests.apply()
        pv = self._cache.pv
        self._extras.apply(self.ident.is_own, self.asm.newest_t_s, pv[0] if pv is not None else None)
        return snap

    # ---------------------------------------------------------------- input
    def poll(self, now_s: float) -> list[Observation]:
        """The newest complete sample since the last poll (attitude + rates + velocity)."""
        try:
            q, w, pv, imu, *_ = self._tick(now_s)
            if q is None or w is None or pv is None:
                return []
            t_s, t_host = q[0], q[2]
            if self._last_q_t is not None and self._last_q_t - 5.0 < t_s <= self._last_q_t:
                return []  # nothing new since the last poll
            self._last_q_t = t_s
            offset = t_s - t_host  # vehicle minus arrival, for the samples without a time stamp
            if abs((w[1] + offset) - t_s) > self.asm.vel_max_age_s:
                return []  # rates stopped: no observation (the watchdog fires)
            self.asm.on_posvel(pv[2] + offset, pv[1], pv[0])
            if imu is not None:
                self.asm.on_imu(imu[1] if imu[1] > 0.0 else imu[2] + offset, imu[0])
            obs = self.asm.attitude(t_s, q[1], w[0], now_s)
            return [obs] if obs is not None else []
        except Exception:  # noqa: BLE001 - per tick
            self.stats.rx_bad += 1
            return []

    def wait_readable(self, timeout_s: float) -> None:
        """Sleep until MAVSDK delivered an attitude sample or timeout_s (the real-time driver's
        sleep). A transport read on the caller's thread is read every ~1 ms meanwhile."""
        timeout_s = max(0.0, min(timeout_s, 0.05))
        ev = self._cache.sample_event
        if self.raw is not None and not self.raw.threaded and not self._closed:
            end = self.clock() + timeout_s
            while True:
                self.raw.pump()
                left = end - self.clock()
                if ev.wait(max(0.0, min(left, 0.001))) or left <= 0:
                    break
        else:
            ev.wait(timeout_s)
        ev.clear()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.raw is not None:
            self.raw.stop_reading()
            self.raw.close_tx()
        self._worker.close()
        try:
            self._drone.destroy()  # plugins first (their deinit stops the setpoint re-send)
        except Exception:  # noqa: BLE001
            pass
        if self.transport is not None:
            try:
                self.transport.close()
            except Exception:  # noqa: BLE001
                pass

    # ---------------------------------------------------------------- plugins
    def _attach(self) -> None:
        """Once MAVSDK found the autopilot: build the plugins and subscribe (caller's thread)."""
        if self._system is not None:
            return
        with self._cache.lock:
            self._system = system = self._cache.system
        if system is None:
            return
        self._plugins = attach(self._plugin_classes(), system, self._cache, self.use_imu)
        self._extras.subscribe(self._plugins["direct"])
        self._worker.plugin = self._plugins["param"]
        self._offboard = self._make_offboard()

    def _plugin_classes(self) -> dict[str, Any]:
        if self._classes is None:
            self._classes = real_plugin_classes()
        return self._classes

    def _make_offboard(self):
        self._setpoint_set = False
        return self._plugin_classes()["offboard"](self._system)
