"""The pymavlink link against the SITL's vehicle endpoint, lockstep in memory."""

from __future__ import annotations

import random

import pytest

from offboard.dialect import px4_mode_name
from offboard.link.faults import WireFaults
from offboard.link.results import Result
from offboard.types import Command
from tests.link.helpers import make, run, until

pytestmark = pytest.mark.lockstep


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_identifies_autopilot_and_reads_hover(autopilot):
    tap, tr, link = make(autopilot)
    run(tap, tr, link, 1.2)
    assert link.info is not None and link.info.autopilot == autopilot
    assert link.dialect is not None and link.dialect.name == autopilot
    assert link.info.system_id == 1 and link.info.component_id == 1
    assert link.hover_thrust_norm == pytest.approx(tap.sim.params[link.dialect.hover_param])
    # our heartbeat: an onboard controller, component 191
    hb = tap.sent("HEARTBEAT")
    assert hb and hb[0].type == 18 and hb[0].get_srcComponent() == 191
    assert link.rc_present is False and link.warnings == []


def test_forced_dialect_wins_over_the_heartbeat():
    tap, tr, link = make("ardupilot", link_kw={"autopilot": "px4"})
    run(tap, tr, link, 1.1)
    assert link.dialect.name == "px4"


def test_ardupilot_streams_only_after_request_with_p3_zero():
    # the EKF's boot wait (40 s) is not the subject: position from the start
    tap, tr, link = make("ardupilot", boot_position_delay_s=0.0)
    assert run(tap, tr, link, 1.2) == []  # heartbeats only
    link.request_telemetry(100.0, tap.t_s)
    obs = run(tap, tr, link, 2.5)
    assert len(obs) > 200
    assert link.rate_hz(31) == pytest.approx(100.0, rel=0.1)
    intervals = [m for m in tap.sent("COMMAND_LONG") if m.command == 511]
    assert intervals and all(m.param3 == 0 for m in intervals)  # what we send, not the vehicle's rule


def test_observation_carries_vehicle_and_host_time():
    tap, tr, link = make("px4")
    run(tap, tr, link, 1.1)
    link.request_telemetry(100.0, tap.t_s)
    obs = run(tap, tr, link, 0.5)
    assert obs
    o = obs[-1]
    assert o.t_s == pytest.approx(tap.t_s, abs=0.03)           # the autopilot's time_boot_ms
    assert o.t_host_s == pytest.approx(tap.t_s, abs=1e-9)      # the poll's now_s (lockstep: the same clock)
    assert all(b.t_s > a.t_s for a, b in zip(obs, obs[1:]))


def test_nan_telemetry_is_dropped_and_counted():
    tap, tr, link = make("px4")
    run(tap, tr, link, 1.1)
    faults = WireFaults()
    faults.nan_attitude = True
    tap.downlink = faults.filter_in
    obs = run(tap, tr, link, 0.5)
    assert obs == []
    assert link.stats.samples_dropped >= 20
    assert "non-finite" in link.last_drop_reason


def test_garbage_bytes_never_raise_and_decoding_resumes():
    tap, tr, link = make("px4")
    run(tap, tr, link, 0.3)
    before = link.stats.samples
    rnd = random.Random(1)
    for _ in range(200):
        tr.feed(bytes(rnd.randrange(256) for _ in range(rnd.randrange(1, 80))))
        link.poll(tap.t_s)
        tr.feed(tap.advance(0.01)[:-3])   # a truncated real packet followed by the rest of the stream
        link.poll(tap.t_s)
    assert link.stats.rx_bad > 0
    run(tap, tr, link, 0.3)
    assert link.stats.samples > before


def test_setpoint_encoding_and_refusal_of_nan():
    tap, tr, link = make("px4")
    run(tap, tr, link, 0.3)
    assert link.send_setpoint(Command(0.0, (0.1, -0.2, 0.3), 0.55), tap.t_s)
    assert not link.send_setpoint(Command(0.0, (float("nan"), 0.0, 0.0), 0.5), tap.t_s)
    assert not link.send_setpoint(Command(0.0, (0.0, 0.0, 0.0), float("inf")), tap.t_s)
    assert not link.send_setpoint(Command(0.0, (0.0, 0.0, 0.0), 1.5), tap.t_s)
    run(tap, tr, link, 0.02)
    sp = tap.sent("SET_ATTITUDE_TARGET")
    assert len(sp) == 1
    m = sp[0]
    assert m.type_mask == 128 and m.target_system == 1 and m.target_component == 1
    assert (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate) == pytest.approx((0.1, -0.2, 0.3), abs=1e-6)
    assert m.thrust == pytest.approx(0.55) and list(m.q) == [1.0, 0.0, 0.0, 0.0]
    assert link.stats.setpoints_refused == 3


def test_modes_results_and_timeouts_px4():
    tap, tr, link = make("px4")
    run(tap, tr, link, 1.1)
    assert link.mode_name == "AUTO.LOITER" and link.mode_is("hold") and link.mode_is("loiter")
    arm = link.arm(True, tap.t_s)
    assert until(tap, tr, link, lambda: arm.done, 1.0)
    assert arm.result is Result.ACCEPTED and arm.ok
    assert until(tap, tr, link, lambda: link.armed, 2.0)
    # armed, no setpoint stream: PX4 refuses OFFBOARD for now
    p = link.set_mode("offboard", tap.t_s)
    assert until(tap, tr, link, lambda: p.done, 1.0)
    assert p.result is Result.TEMPORARILY_REJECTED and not p.ok
    # no answer at all -> our own TIMEOUT, never a MAV_RESULT
    tap.uplink = lambda b: b""
    p2 = link.set_mode("land", tap.t_s)
    run(tap, tr, link, 2.0)
    assert p2.result is Result.TIMEOUT and p2.result.ours and "COMMAND_ACK" in p2.describe()
    assert px4_mode_name((3 << 24) | (4 << 16)) == "AUTO.LOITER"


def test_newer_request_supersedes_and_no_vehicle_is_said_so():
    tap, tr, link = make("px4")
    p0 = link.set_mode("hold", 0.0)
    assert p0.result is Result.NO_VEHICLE and "no vehicle" in p0.describe()
    run(tap, tr, link, 1.1)
    tap.uplink = lambda b: b""
    a = link.set_mode("hold", tap.t_s)
    b = link.set_mode("land", tap.t_s)
    assert a.result is Result.SUPERSEDED and not b.done
    assert link.set_mode("no-such-mode", tap.t_s).result is Result.UNSUPPORTED


def test_ardupilot_hold_is_guided_and_guid_options_bit3_is_set():
    tap, tr, link = make("ardupilot", params={"GUID_OPTIONS": 0})
    run(tap, tr, link, 1.2)
    p = link.prepare_offboard(tap.t_s)
    assert until(tap, tr, link, lambda: p.done, 2.0)
    assert p.ok, p.describe()
    assert int(tap.sim.params["GUID_OPTIONS"]) & 8
    assert tap.sim.params["GUID_TIMEOUT"] == pytest.approx(0.5)
    # already right: accepted at once, nothing written
    n = len(tap.sent("PARAM_SET"))
    assert link.prepare_offboard(tap.t_s).ok
    assert len(tap.sent("PARAM_SET")) == n
    # and given back at the end with the types the vehicle reported
    assert sorted(link.restore_params(tap.t_s)) == ["GUID_OPTIONS", "GUID_TIMEOUT"]
    run(tap, tr, link, 0.2)
    assert tap.sim.params["GUID_OPTIONS"] == 0 and tap.sim.params["GUID_TIMEOUT"] == pytest.approx(3.0)
    m = link.set_mode("hold", tap.t_s)
    assert "GUIDED" in m.describe()
