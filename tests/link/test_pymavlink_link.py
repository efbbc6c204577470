"""The pymavlink link against a fake autopilot, lockstep over the in-memory transport."""

from __future__ import annotations

import math

import pytest

from offboard.link.base import RESULT_ACCEPTED, RESULT_DENIED, RESULT_TEMPORARILY_REJECTED, RESULT_TIMEOUT
from offboard.dialect import px4_mode_name
from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from offboard.types import Command
from tests.link.fake_autopilot import FakeAutopilot


def make(autopilot="px4", **kw):
    fake = FakeAutopilot(autopilot, **kw)
    tr = MemoryTransport(fake.receive)
    link = PymavlinkLink(tr)
    return fake, tr, link


def run(fake, tr, link, seconds, dt=0.01):
    obs = []
    for _ in range(int(round(seconds / dt))):
        tr.feed(fake.advance(dt))
        obs += link.poll(fake.t_s)
        link.service(fake.t_s)
    return obs


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_identifies_autopilot_and_reads_hover(autopilot):
    fake, tr, link = make(autopilot)
    run(fake, tr, link, 1.2)
    assert link.info is not None and link.info.autopilot == autopilot
    assert link.info.system_id == 1 and link.info.component_id == 1
    assert link.hover_thrust_norm == pytest.approx(0.5 if autopilot == "px4" else 0.39)
    # our heartbeat: an onboard controller, component 191
    hb = [m for m in fake.received if m.get_type() == "HEARTBEAT"]
    assert hb and hb[0].type == 18 and hb[0].get_srcComponent() == 191


def test_ardupilot_streams_only_after_request_with_p3_zero():
    fake, tr, link = make("ardupilot")
    assert run(fake, tr, link, 1.2) == []  # heartbeats only
    link.request_telemetry(100.0, fake.t_s)
    obs = run(fake, tr, link, 2.5)
    assert len(obs) > 200
    assert all(r == RESULT_ACCEPTED for c, r in fake.acks if c == 511)
    assert link.rate_hz(31) == pytest.approx(100.0, rel=0.1)


def test_observation_fields_and_timestamps():
    fake, tr, link = make("px4")
    fake.vel = [0.3, -0.2, 0.1]
    fake.frozen = True
    obs = run(fake, tr, link, 0.5)
    assert obs
    o = obs[-1]
    assert o.t_s == pytest.approx(fake.t_s, abs=0.05)  # autopilot's time_boot_ms
    assert o.vel_ned_m_s == pytest.approx((0.3, -0.2, 0.1), abs=1e-6)
    assert all(b.t_s > a.t_s for a, b in zip(obs, obs[1:]))


def test_nan_telemetry_is_dropped_and_counted():
    fake, tr, link = make("px4")
    run(fake, tr, link, 0.3)
    fake.nan_attitude = True
    obs = run(fake, tr, link, 0.5)
    assert obs == []
    assert link.stats.samples_dropped >= 20
    assert "non-finite" in link.last_drop_reason


def test_garbage_bytes_never_raise():
    fake, tr, link = make("px4")
    run(fake, tr, link, 0.3)
    before = link.stats.samples
    import random
    rnd = random.Random(1)
    for _ in range(200):
        tr.feed(bytes(rnd.randrange(256) for _ in range(rnd.randrange(1, 80))))
        link.poll(fake.t_s)
        # a truncated real packet followed by the rest of the stream
        tr.feed(fake.advance(0.01)[:-3])
        link.poll(fake.t_s)
    assert link.stats.rx_bad > 0
    run(fake, tr, link, 0.3)
    assert link.stats.samples > before  # still decoding after the garbage


def test_setpoint_encoding_and_refusal_of_nan():
    fake, tr, link = make("px4")
    run(fake, tr, link, 0.3)
    assert link.send_setpoint(Command(0.0, (0.1, -0.2, 0.3), 0.55), fake.t_s)
    assert not link.send_setpoint(Command(0.0, (float("nan"), 0.0, 0.0), 0.5), fake.t_s)
    assert not link.send_setpoint(Command(0.0, (0.0, 0.0, 0.0), float("inf")), fake.t_s)
    assert not link.send_setpoint(Command(0.0, (0.0, 0.0, 0.0), 1.5), fake.t_s)
    run(fake, tr, link, 0.02)
    sp = [m for m in fake.received if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert len(sp) == 1
    m = sp[0]
    assert m.type_mask == 128 and m.target_system == 1 and m.target_component == 1
    assert (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate) == pytest.approx((0.1, -0.2, 0.3), abs=1e-6)
    assert m.thrust == pytest.approx(0.55) and list(m.q) == [1.0, 0.0, 0.0, 0.0]
    assert link.stats.setpoints_refused == 3


def test_modes_and_acks_px4():
    fake, tr, link = make("px4")
    run(fake, tr, link, 1.1)
    assert link.mode_name == "AUTO.LOITER" and link.mode_is("hold")
    arm = link.arm(True, fake.t_s)
    run(fake, tr, link, 0.1)
    assert arm.ok
    run(fake, tr, link, 1.0)
    assert link.armed
    # armed, no stream: OFFBOARD is temporarily rejected
    p = link.set_mode("offboard", fake.t_s)
    run(fake, tr, link, 0.1)
    assert p.result == RESULT_TEMPORARILY_REJECTED
    # no answer at all -> timeout
    fake_receive = tr._sink
    tr._sink = lambda b: None
    p2 = link.set_mode("land", fake.t_s)
    run(fake, tr, link, 2.0)
    assert p2.result == RESULT_TIMEOUT
    tr._sink = fake_receive
    assert px4_mode_name((3 << 24) | (4 << 16)) == "AUTO.LOITER"


def test_ardupilot_guid_options_bit3_is_set():
    fake, tr, link = make("ardupilot", guid_options=0)
    run(fake, tr, link, 1.2)
    p = link.prepare_offboard(fake.t_s)
    run(fake, tr, link, 0.2)
    assert p.ok, p.describe()
    assert int(fake.params["GUID_OPTIONS"]) & 8
    # already set: accepted at once, nothing written
    n = len([m for m in fake.received if m.get_type() == "PARAM_SET"])
    assert link.prepare_offboard(fake.t_s).ok
    assert len([m for m in fake.received if m.get_type() == "PARAM_SET"]) == n


def test_ardupilot_denies_nonzero_p3():
    """Our fake reproduces the ArduPilot rule; the link must therefore send p3 = 0."""
    fake, tr, link = make("ardupilot")
    run(fake, tr, link, 1.1)
    link.command_long(511, (31, 10000, 1.0), fake.t_s, "bad interval")
    run(fake, tr, link, 0.1)
    assert (511, RESULT_DENIED) in fake.acks
    link.request_telemetry(50.0, fake.t_s)
    run(fake, tr, link, 0.1)
    sent = [m for m in fake.received if m.get_type() == "COMMAND_LONG" and m.command == 511]
    assert all(m.param3 == 0 for m in sent[1:])
