"""Verdicts that mean what they say: a fault's designed outcome depends on its duration, and
the JSON has the same keys whichever loop and link flew it."""

from __future__ import annotations

import pytest

from offboard.config import load_config
from offboard.runtime.clock import SimClock
from offboard.runtime.faults import FaultInjector, parse_fault
from offboard.runtime.machine import Mission, MissionParams
from offboard.runtime.runner import FlightRunner
from tests.runtime.fake_link import FakeLink

# ArduPilot's SITL boots for 40 s of sim time (its EKF) like the real one: 2 s here where
# the boot is not what a test is about (test_realtime_udp waits for a real one)
BOOT_S = 2.0

TIMEOUTS = {"target": 0.5, "telemetry": 0.3, "link": 1.5}


@pytest.mark.unit
@pytest.mark.parametrize("spec, want", [
    ("target-loss@3:0.3", {"converged"}),                        # 0.3 s < target_timeout 0.5 s
    ("target-loss@3:0.5", {"converged", "hold:target-lost"}),    # at the limit: either
    ("target-loss@3:0.8", {"hold:target-lost"}),
    ("target-loss@3", {"hold:target-lost"}),
    ("telemetry-loss@3:0.1", {"converged"}),
    ("nan-telemetry@3:1", {"hold:telemetry-stale"}),
    ("link-loss@3:0.1", {"converged"}),
    ("link-loss@3:1", {"hold:telemetry-stale"}),                 # the telemetry goes stale first
    ("link-loss@3:3", {"aborted:link-lost"}),
    ("pilot-takeover@3:0.1", {"aborted:pilot-takeover"}),        # a mode switch trips at once
])
def test_designed_outcome_depends_on_duration(spec, want):
    assert parse_fault(spec).designed(TIMEOUTS) == want


def _sim(autopilot, fault):
    from sitl.harness.lockstep import fly_lockstep
    from sitl.camera import SimCamera
    from sitl.server import SimVehicle

    cfg = load_config(None, autopilot=autopilot)
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg)
    v = SimVehicle(autopilot, seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=BOOT_S if autopilot == "ardupilot" else None)
    return fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=30.0), autopilot=autopilot,
                        bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), faults=[parse_fault(fault)])


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot, fault", [("px4", "target-loss@3:0.3"), ("ardupilot", "target-loss@3:0.3"),
                                              ("px4", "telemetry-loss@3:0.15"), ("px4", "link-loss@3:0.15")])
def test_fault_shorter_than_its_timeout_is_ridden_through_and_safe(autopilot, fault):
    r = _sim(autopilot, fault)
    s = r.summary
    assert r.outcome == "converged" and s["failsafes"] == [], s["message"]
    assert s["faults_fired"] and r.safe and r.exit_status == 0, s["safe_state_message"]
    assert "ridden through" in s["safe_state_message"]


@pytest.mark.lockstep
def test_link_loss_between_the_timeouts_holds_and_is_safe():
    r = _sim("px4", "link-loss@3:0.6")
    assert r.outcome == "hold:telemetry-stale" and r.safe and r.exit_status == 0, r.summary["safe_state_message"]


@pytest.mark.lockstep
def test_fault_longer_than_its_timeout_that_rides_through_would_not_be_safe():
    """The verdict can fail: a ridden-through outcome where the fault had to trip is NOT SAFE."""
    from offboard.runtime.report import judge

    inj = FaultInjector([parse_fault("target-loss@3:2")])
    inj.fired.append("target-loss")
    safe, why = judge("converged", inj, TIMEOUTS, crashed=False, airborne=True, sent_after_stop=0)
    assert not safe and "designed hold:target-lost" in why


@pytest.mark.unit
def test_json_has_the_same_keys_in_lockstep_and_real_time():
    """A real-time run (a fake link that never answers, MonotonicClock) and a lockstep one."""
    cfg = load_config(None, autopilot="px4")
    link = FakeLink(heartbeat=False)
    m = Mission(cfg, link, MissionParams(connect_timeout_s=0.05))
    rt = FlightRunner(m, link, time_clock(), link_name="udp").run_realtime(cfg.control.rate_hz, 2.0)
    assert rt.outcome == "aborted:no-heartbeat"
    link2 = FakeLink(heartbeat=False)
    m2 = Mission(cfg, link2, MissionParams(connect_timeout_s=0.05))
    clock = SimClock()
    ls = FlightRunner(m2, link2, clock).run_lockstep(lambda dt: clock.advance(dt), cfg.control.rate_hz, 2.0)
    assert ls.outcome == "aborted:no-heartbeat"
    assert list(rt.to_json()) == list(ls.to_json())
    for key in ("log_dir", "position_source", "final_error_m", "estimate_error_m", "faults", "safe_state"):
        assert key in rt.to_json()


def time_clock():
    from offboard.runtime.clock import MonotonicClock

    return MonotonicClock()


@pytest.mark.unit
def test_time_limit_hands_back_instead_of_leaving_the_vehicle_in_offboard():
    cfg = load_config(None, autopilot="px4")
    link = FakeLink(autopilot="px4", mode_name="AUTO.LOITER")
    m = Mission(cfg, link, MissionParams(takeoff_alt_m=None, servo_duration_s=None))
    clock = SimClock()
    bearings = ((0.1, 0.0, 0.995), (-0.1, 0.0, 0.995), (0.0, 0.1, 0.995), (0.0, -0.1, 0.995))
    r = FlightRunner(m, link, clock, bearings=lambda o: bearings[: len(cfg.target.points_m)],
                     goal_ned_m=(5.0, 0.0, -3.0), linger_s=0.0).run_lockstep(lambda dt: clock.advance(dt),
                                                                              cfg.control.rate_hz, 8.0)
    assert r.outcome == "aborted:time-limit" and m.finished
    assert link.requested_modes[-1] == "hold" and link.mode_name == "AUTO.LOITER"
    assert any(f.kind == "stop" for f in m.failsafes)


@pytest.mark.unit
def test_outcome_type_is_the_summary_string():
    from offboard.runtime.state import Outcome, State

    o = Outcome.parse("hold:target-lost")
    assert o.kind == "hold" and o.reason == "target-lost" and str(o) == "hold:target-lost" and o == "hold:target-lost"
    assert Outcome("done") == "done" and str(Outcome("done")) == "done"
    with pytest.raises(ValueError):
        Outcome("maybe")
    assert State.SERVO == "servo" and f"{State.SERVO}" == "servo"
