"""PX4 and ArduPilot over raw MAVLink (pymavlink's generated codec), on any Transport.

We are an onboard component (MAV_TYPE_ONBOARD_CONTROLLER, component 191) and speak MAVLink 2.
The link is non-blocking and clock-agnostic (base.py: every call takes the driving clock's
now_s; nothing here reads a clock). What each autopilot needs is its Dialect
(offboard/dialect.py); the pieces every link shares are identity.py (HEARTBEAT, identify,
modes, other systems), assembly.py (samples), requests.py (pending requests) and params.py.
  PX4: SET_ATTITUDE_TARGET type_mask 128 (rates only), thrust normalised 0..1; takeoff height
       MIS_TAKEOFF_ALT then NAV_TAKEOFF with NaN position/altitude.
  ArduCopter: setpoints only act in GUIDED / GUIDED_NOGPS; all three rate bits set together
       (mask 128); thrust means throttle only with GUID_OPTIONS bit 3 (checked, set if clear);
       SET_MESSAGE_INTERVAL needs p3 = 0; NAV_TAKEOFF p7 = height.
Per-tick methods never raise: bad bytes and bad samples are counted and dropped.
"""

from __future__ import annotations

import math
import select
import time
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.baselines.setpoints import PositionSetpoint, VelocitySetpoint, finite_target_fields
from offboard.dialect import MAV_AUTOPILOT_INVALID
from offboard.link import identity
from offboard.link.assembly import SampleAssembler
from offboard.link.base import EstimatorStatus, LinkStats, SensorHealth
from offboard.link.params import ParamSet, ParamStore, PrepareOffboard
from offboard.link.pymavlink_rx import MavlinkReceiver
from offboard.link.pymavlink_tx import MavlinkCommands
from offboard.link.requests import Requests
from offboard.link.signing import setup_signing
from offboard.link.transport import Transport
from offboard.link.truth import TruthTracker
from offboard.types import Command, Observation, TruthSample

OUR_COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
MAV_STATE_ACTIVE = 4
TYPE_MASK_RATES_ONLY = 128  # ATTITUDE_IGNORE: body rates + thrust


class PymavlinkLink(identity.IdentityViews, MavlinkCommands, MavlinkReceiver):
    """VehicleLink over a byte Transport.

    vel_max_age_s: an attitude sample is paired with the newest LOCAL_POSITION_NED only if
    their autopilot time stamps differ by less than this; otherwise no observation is made
    (the telemetry watchdog then fires, as it should when velocity stops).
    autopilot: 'px4' | 'ardupilot' forces that dialect (None: identified from the HEARTBEAT).
    expected_sysid: accept no other system as the vehicle (None: the first autopilot heard).
    offboard_loss_timeout_s: what prepare_offboard sets COM_OF_LOSS_T / GUID_TIMEOUT to (s).
    heartbeat_hz: HEARTBEAT rate requested with the telemetry (mode changes seen sooner).
    imu_max_age_s: the newest IMU sample is attached if within this of the attitude's time.
    signing_key: 32 bytes (signing.load_key): sign everything sent, refuse what is not signed.
    on_rx / on_tx: optional callbacks (now_s, raw bytes) for the flight recorder.
    """

    def __init__(self, transport: Transport, *, system_id: int = 1, component_id: int = OUR_COMPONENT_ID,
                 vel_max_age_s: float = 0.3, autopilot: str | None = None, expected_sysid: int | None = None,
                 offboard_loss_timeout_s: float = 0.5, heartbeat_hz: float = 10.0,
                 imu_max_age_s: float = 0.05, signing_key: bytes | None = None,
                 on_rx: Callable[[float, bytes], None] | None = None,
                 on_tx: Callable[[float, bytes], None] | None = None):
        self.transport = transport
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.signed = signing_key is not None
        if signing_key is not None:
            setup_signing(self.mav, signing_key)
        self.stats = LinkStats()
        self.ident = identity.Identity(self.stats, autopilot, expected_sysid)
        self.asm = SampleAssembler(self.stats, vel_max_age_s, imu_max_age_s)
        self._truth = TruthTracker()
        self._origin_asked_s: float | None = None
        self._origin_tries = 0
        self.heartbeat_hz = heartbeat_hz
        self.offboard_loss_timeout_s = offboard_loss_timeout_s
        self.on_rx, self.on_tx = on_rx, on_tx
        self.store = ParamStore()
        self.params = self.store.values          # name -> value, as the autopilot reported it
        self.statustext: list[tuple[float, int, str]] = []
        self.rc_present = False
        self.rc_input: tuple[int, int, tuple[int, ...]] | None = None   # newest RC_CHANNELS
        self.estimator: EstimatorStatus | None = None   # newest ESTIMATOR_STATUS / EKF_STATUS_REPORT
        self.sensors: SensorHealth | None = None        # newest SYS_STATUS
        self.changed_params: dict[str, float] = {}  # name -> value before prepare_offboard
        self._restores: list = []                   # restore_params' PARAM_SETs, until answered
        self._cmds = Requests()
        self._param_sets: dict[str, ParamSet] = {}
        self._prep: PrepareOffboard | None = None
        self._prep_retry_s = -1e9
        self._last_rx_s: float | None = None
        self._last_hb_s: float | None = None
        self._last_hb_sent_s: float | None = None
        self._t0_s: float | None = None
        self._last_quat_t: float | None = None
        self._landed_state: int | None = None
        self._rate_window: dict[int, int] = {}
        self._rates_hz: dict[int, float] = {}
        self._rate_check_s: float | None = None
        self.stopped_streams: list[int] = []        # message ids stop_stream stopped, until restored
        self._now_s = 0.0

    # ---------------------------------------------------------------- state views
    @property
    def truth(self) -> TruthSample | None:
        """The newest simulator ground truth in local NED (None on a real vehicle)."""
        return self._truth.sample

    @property
    def truth_origin(self) -> str:
        """How truth is placed: 'gps-global-origin', 'anchored' (to the estimate), '' (none yet)."""
        return self._truth.origin_source

    @property
    def landed(self) -> bool | None:
        """From EXTENDED_SYS_STATE (1 = on ground), None when not streamed."""
        return None if self._landed_state is None else self._landed_state == 1

    @property
    def pos_ned_m(self) -> tuple[float, float, float] | None:
        v = self.asm.posvel
        return v[2] if v is not None else None

    @property
    def hover_thrust_norm(self) -> float | None:
        d = self.dialect
        return d.hover_ok(self.params.get(d.hover_param)) if d is not None else None

    def rate_hz(self, msg_id: int) -> float:
        """Measured arrival rate of a message id over the last ~1 s window (Hz)."""
        return self._rates_hz.get(msg_id, 0.0)

    def mode_is(self, generic: str) -> bool:
        return self.ident.mode_is(generic)

    # ---------------------------------------------------------------- output
    def _send(self, msg) -> None:
        """Write one pymavlink message (signed when signing is set up) and step the sequence
        number (pack() leaves it; pymavlink's send() steps it the same way)."""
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

    def _target(self) -> tuple[int, int]:
        info = self.info
        return (info.system_id, info.component_id) if info else (1, 1)

    def send_heartbeat(self, now_s: float) -> None:
        self._last_hb_sent_s = now_s
        self._send(self.mav.heartbeat_encode(identity.MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                             MAV_STATE_ACTIVE))

    def send_setpoint(self, cmd: Command, now_s: float) -> bool:
        """SET_ATTITUDE_TARGET, body rates (rad/s FRD) + normalised thrust, type_mask 128.
        The quaternion is ignored (mask) but sent unit because ArduPilot validates it."""
        self._now_s = now_s
        try:
            wx, wy, wz = cmd.rate_frd_rad_s
            th = cmd.thrust_norm
            ok = all(isinstance(x, (int, float)) and math.isfinite(x) for x in (wx, wy, wz, th)) and 0.0 <= th <= 1.0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            self.stats.setpoints_refused += 1
            return False
        ts, tc = self._target()
        self._send(self.mav.set_attitude_target_encode(self._boot_ms(now_s), ts, tc, TYPE_MASK_RATES_ONLY,
                                                       (1.0, 0.0, 0.0, 0.0), float(wx), float(wy), float(wz),
                                                       float(th)))
        self.stats.setpoints_sent += 1
        return True

    def send_position_target(self, sp: "VelocitySetpoint | PositionSetpoint", now_s: float) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED) from position_target_fields(sp):
        a velocity + yaw-rate or a position (+ yaw) target, already inside its envelope. False,
        and nothing sent, for a non-finite one (or anything that is not a setpoint)."""
        self._now_s = now_s
        f = finite_target_fields(sp)
        if f is None:
            self.stats.setpoints_refused += 1
            return False
        ts, tc = self._target()
        self._send(self.mav.set_position_target_local_ned_encode(
            self._boot_ms(now_s), ts, tc, f["coordinate_frame"], f["type_mask"], f["x"], f["y"], f["z"],
            f["vx"], f["vy"], f["vz"], f["afx"], f["afy"], f["afz"], f["yaw"], f["yaw_rate"]))
        self.stats.setpoints_sent += 1
        return True

    # ---------------------------------------------------------------- periodic
    def service(self, now_s: float) -> None:
        """Heartbeat at 1 Hz, request timeouts, rate measurement. Never raises."""
        self._now_s = now_s
        try:
            if self._last_hb_sent_s is None or now_s - self._last_hb_sent_s >= 1.0:
                self.send_heartbeat(now_s)
            self._cmds.expire(now_s)
            for p in [p for p in self._restores if p.done]:
                self._restores.remove(p)
                if not p.ok:  # the user's value was not given back: say so, loudly, once
                    self.ident.warnings.append(f"parameter not restored: {p.describe()}")
            if (self._truth.origin_source != "gps-global-origin" and self._origin_asked_s is not None
                    and now_s - self._origin_asked_s >= 2.0 and self._origin_tries < 60):
                # the EKF origin is set only once it has a position (ArduPilot: ~40 s after boot)
                self._origin_tries += 1
                self.request_origin(now_s)
            prep = self._prep
            if prep is not None and not prep.pend.done:
                prep.expire(now_s)
                if not prep.pend.done and now_s - self._prep_retry_s >= 0.5:
                    self._prep_retry_s = now_s
                    for name in prep.names():
                        if name not in prep.good:
                            self._prep_step(name, now_s)
            if self._rate_check_s is None:
                self._rate_check_s = now_s
            elif now_s - self._rate_check_s >= 1.0:
                span = now_s - self._rate_check_s
                self._rates_hz = {k: n / span for k, n in self._rate_window.items()}
                self._rate_window = {k: 0 for k in self._rate_window}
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
        if self.signed and self.mav.signing.reject_count != self.stats.unsigned:
            if self.stats.unsigned == 0:
                self.ident.warnings.append("unsigned or wrongly signed MAVLink refused (a signing key is set): "
                                           "is the autopilot signing with the same key?")
            self.stats.unsigned = self.mav.signing.reject_count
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
        """Give back the streams we stopped (their default rates), then close the transport."""
        self.restore_streams(self._now_s)
        try:
            self.transport.close()
        except Exception:  # noqa: BLE001
            pass

