"""Hostile byte streams into the pymavlink link (bounded: a few seconds): random bytes,
truncated, oversize and wrong-CRC frames, valid frames with absurd values (NaN, inf, 1e30,
non-unit quaternions), replayed packets, and requests answered by garbage. Never an exception;
every observation is valid; every setpoint that reaches the wire is finite and inside the
envelope (safety/envelope.py's clamp_to_envelope is the last gate, as in the runtime)."""

from __future__ import annotations

import math
import types

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from offboard.safety.envelope import clamp_to_envelope, command_in_envelope
from offboard.safety.watchdog import observation_problem
from offboard.types import Command

pytestmark = pytest.mark.unit

LIMITS = types.SimpleNamespace(max_rate_rad_s=2.0, max_yaw_rate_rad_s=1.0, thrust_min_norm=0.05,
                               thrust_max_norm=0.95, max_tilt_deg=35.0)
ABSURD = st.one_of(st.floats(width=32), st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -1e30, 0.0]))
U32 = st.integers(0, 2**32 - 1)


def _enc(sysid: int = 1, compid: int = 1) -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def _frame(draw, enc) -> bytes:
    """One valid (CRC-correct) frame from the vehicle with arbitrary field values."""
    f = lambda: draw(ABSURD)  # noqa: E731
    kind = draw(st.sampled_from(["pair"] * 6 + ["quat", "att", "pos", "imu", "raw_imu", "hil", "sim", "origin", "hb", "ack",
                                 "param", "rc", "ext", "text"]))
    t_ms = draw(U32)
    if kind == "pair":  # plausible but wild: a sample the link accepts, with rates up to 30 rad/s
        q = [draw(st.floats(-1, 1)) for _ in range(4)]
        n = math.sqrt(sum(c * c for c in q)) or 1.0
        r = st.floats(-30, 30)
        v = st.floats(-90, 90)
        p1 = enc.local_position_ned_encode(t_ms, draw(v), draw(v), draw(v), draw(v), draw(v), draw(v))
        b = bytes(p1.pack(enc))
        enc.seq = (enc.seq + 1) % 256
        m = enc.attitude_quaternion_encode(t_ms, *(c / n for c in q) if n > 0.1 else (1.0, 0.0, 0.0, 0.0),
                                           draw(r), draw(r), draw(r))
        b += bytes(m.pack(enc))
        enc.seq = (enc.seq + 1) % 256
        return b
    if kind == "quat":
        m = enc.attitude_quaternion_encode(t_ms, f(), f(), f(), f(), f(), f(), f())
    elif kind == "att":
        m = enc.attitude_encode(t_ms, f(), f(), f(), f(), f(), f())
    elif kind == "pos":
        m = enc.local_position_ned_encode(t_ms, f(), f(), f(), f(), f(), f())
    elif kind == "imu":
        m = enc.highres_imu_encode(draw(st.integers(0, 2**63)), f(), f(), f(), f(), f(), f(), f(), f(), f(),
                                   f(), f(), f(), f(), 0)
    elif kind == "raw_imu":
        i16 = st.integers(-32768, 32767)
        m = enc.raw_imu_encode(draw(st.integers(0, 2**63)), draw(i16), draw(i16), draw(i16), 0, 0, 0, 0, 0, 0)
    elif kind == "hil":
        i32, i16 = st.integers(-2**31, 2**31 - 1), st.integers(-32768, 32767)
        m = enc.hil_state_quaternion_encode(draw(st.integers(0, 2**63)), [f(), f(), f(), f()], f(), f(), f(),
                                            draw(i32), draw(i32), draw(i32), draw(i16), draw(i16), draw(i16),
                                            0, 0, 0, 0, 0)
    elif kind == "sim":
        m = enc.sim_state_encode(*[f() for _ in range(21)], draw(st.integers(-2**31, 2**31 - 1)),
                                 draw(st.integers(-2**31, 2**31 - 1)))
    elif kind == "origin":
        i32 = st.integers(-2**31, 2**31 - 1)
        m = enc.gps_global_origin_encode(draw(i32), draw(i32), draw(i32))
    elif kind == "hb":
        m = enc.heartbeat_encode(draw(st.integers(0, 255)), draw(st.sampled_from([3, 12, 8, 0])),
                                 draw(st.integers(0, 255)), draw(U32), 4)
    elif kind == "ack":
        m = enc.command_ack_encode(draw(st.sampled_from([176, 400, 22, 511, 512, 0, 65535])), draw(st.integers(0, 255)))
    elif kind == "param":
        name = draw(st.sampled_from([b"MPC_THR_HOVER", b"COM_OF_LOSS_T", b"GUID_OPTIONS", b"GUID_TIMEOUT",
                                     b"MOT_THST_HOVER", b"\xff\xfe", b""]))
        m = enc.param_value_encode(name, f(), draw(st.integers(0, 255)), 10, 0)
    elif kind == "rc":
        m = enc.rc_channels_encode(t_ms, draw(st.integers(0, 255)), *([1500] * 18), draw(st.integers(0, 255)))
    elif kind == "ext":
        m = enc.extended_sys_state_encode(0, draw(st.integers(0, 255)))
    else:
        m = enc.statustext_encode(draw(st.integers(0, 255)), draw(st.binary(max_size=50)))
    b = bytes(m.pack(enc))
    enc.seq = (enc.seq + 1) % 256
    return b


@st.composite
def chunks(draw):
    enc, other = _enc(), _enc(draw(st.integers(2, 255)))
    sent: list[bytes] = []
    out = []
    for _ in range(draw(st.integers(1, 25))):
        how = draw(st.sampled_from(["frame", "frame", "frame", "random", "truncated", "oversize", "crc",
                                    "replay", "foreign"]))
        if how == "random":
            out.append(draw(st.binary(min_size=1, max_size=300)))
            continue
        if how == "replay" and sent:
            out.append(draw(st.sampled_from(sent)))
            continue
        b = _frame(draw, other if how == "foreign" else enc)
        sent.append(b)
        if how == "truncated":
            b = b[:draw(st.integers(1, max(1, len(b) - 1)))]
        elif how == "oversize":  # claims a 255-byte payload and delivers junk
            b = b[:1] + b"\xff" + b[2:10] + draw(st.binary(min_size=255, max_size=300))
        elif how == "crc":
            b = b[:-1] + bytes([b[-1] ^ 0x5A])
        out.append(b)
    return out, draw(st.lists(st.sampled_from(["offboard", "hold", "brake", "land", "arm", "prep", "param",
                                               "restore", "telemetry"]), max_size=4))


def _identified_link(autopilot: int):
    wire: list[bytes] = []
    tr = MemoryTransport(wire.append)
    link = PymavlinkLink(tr)
    enc = _enc()
    tr.feed(bytes(enc.heartbeat_encode(2, autopilot, 1, 0, 3).pack(enc)))
    link.poll(0.0)
    assert link.info is not None
    return link, tr, wire


@settings(max_examples=150, deadline=400, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(data=chunks(), autopilot=st.sampled_from([3, 12]))
def test_hostile_streams_never_raise_and_never_reach_the_wire_unsafe(data, autopilot):
    stream, requests = data
    link, tr, wire = _identified_link(autopilot)
    t = 0.0
    for i, chunk in enumerate(stream):
        t += 0.01
        tr.feed(chunk)
        for obs in link.poll(t):
            assert observation_problem(obs) is None
            assert obs.t_host_s == t
            # a hostile "controller": the sample's own numbers, scaled up, as the command
            raw = Command(obs.t_s, tuple(r * 1e3 for r in obs.rate_frd_rad_s), obs.vel_ned_m_s[0] * 1e6)
            safe, _ = clamp_to_envelope(raw, obs, LIMITS, link.hover_thrust_norm or 0.5)
            link.send_setpoint(safe, t)
        link.send_setpoint(Command(t, (math.nan, 1e30, -math.inf), math.nan), t)  # refused, never sent
        link.service(t)
        if i < len(requests):
            r = requests[i]
            {"arm": lambda: link.arm(True, t), "prep": lambda: link.prepare_offboard(t),
             "param": lambda: link.set_param("COM_OF_LOSS_T", 0.5, t),
             "restore": lambda: link.restore_params(t),
             "telemetry": lambda: link.request_telemetry(100.0, t)}.get(r, lambda: link.set_mode(r, t))()
        _ = (link.truth, link.mode_name, link.armed, link.hover_thrust_norm, link.rc_present, link.warnings)
    link.service(t + 10.0)
    assert link.stats.setpoints_refused >= len(stream)   # the NaN command, every time
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True
    for m in rx.parse_buffer(b"".join(wire)) or []:
        assert m.get_msgId() >= 0, "the link sent a malformed frame"
        if m.get_type() == "SET_ATTITUDE_TARGET":
            cmd = Command(0.0, (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate), m.thrust)
            assert command_in_envelope(cmd, LIMITS), cmd
        if m.get_type() in ("COMMAND_LONG", "PARAM_SET"):
            vals = [getattr(m, k) for k in ("param1", "param2", "param3") if hasattr(m, k)]
            assert all(not math.isinf(v) for v in vals)


class _HostileVehicle:
    """The SITL's vehicle with hostile bytes mixed into its stream at chosen steps (and some of
    its own packets corrupted); records every setpoint the product sent it."""

    def __init__(self, autopilot: str, injections: dict[int, bytes], corrupt_every: int):
        from sitl.server import SimVehicle
        # the ArduPilot EKF's 40 s boot wait is not the subject (the flight must stream)
        self.sim = SimVehicle(autopilot, boot_position_delay_s=0.0 if autopilot == "ardupilot" else None)
        self.injections, self.corrupt_every = injections, corrupt_every
        self.steps = 0
        self.setpoints: list = []
        self._rx = mavlink.MAVLink(None)
        self._rx.robust_parsing = True

    def __getattr__(self, name):  # truth, t_s, crashed, pilot_set_mode, ... from the SITL
        return getattr(self.sim, name)

    def receive(self, data: bytes) -> None:
        for m in self._rx.parse_buffer(data) or []:
            if m.get_type() == "SET_ATTITUDE_TARGET":
                self.setpoints.append(m)
        self.sim.receive(data)

    def advance(self, dt_s: float) -> bytes:
        self.steps += 1
        out = self.sim.advance(dt_s)
        if self.corrupt_every and self.steps % self.corrupt_every == 0 and len(out) > 12:
            out = out[:11] + bytes([out[11] ^ 0xFF]) + out[12:]   # a flipped payload byte: bad CRC
        return out + self.injections.get(self.steps, b"")


@pytest.mark.lockstep
@settings(max_examples=3, deadline=20000, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
          derandomize=True)
@given(data=st.data(), autopilot=st.sampled_from(["px4", "ardupilot"]))
def test_hostile_bytes_during_a_real_flight_never_reach_the_vehicle_as_unsafe_setpoints(data, autopilot):
    """The runtime's own mission (takeoff, engage, servo) with hostile frames injected into the
    vehicle's stream: every SET_ATTITUDE_TARGET the vehicle got is finite and in the envelope."""
    from offboard.config import load_config
    from sitl.harness.lockstep import fly_lockstep
    from offboard.runtime.machine import MissionParams
    from sitl.camera import SimCamera

    stream, _ = data.draw(chunks())
    steps = data.draw(st.lists(st.integers(100, 1200), min_size=len(stream), max_size=len(stream)))
    veh = _HostileVehicle(autopilot, dict(zip(steps, stream)), data.draw(st.sampled_from([0, 37, 101])))
    cfg = load_config(None, autopilot=autopilot)
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, 0.0, seed=0)
    fly_lockstep(veh, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=4.0), autopilot=autopilot,
                 bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), max_time_s=14.0, linger_s=0.5)
    assert veh.setpoints, "the flight never streamed: nothing was tested"
    for m in veh.setpoints:
        cmd = Command(0.0, (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate), m.thrust)
        assert command_in_envelope(cmd, cfg.limits), cmd
