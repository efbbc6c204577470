"""Truth where it exists: the flight is judged by the simulator's truth whenever the link (or
the SITL in lockstep) has it, with the estimate's error beside it; without truth the JSON says
the verdict is the estimate's."""

from __future__ import annotations

import pytest

from offboard.config import load_config
from offboard.runtime.camera_pose import CameraPose
from offboard.runtime.clock import SimClock
from offboard.runtime.machine import Mission, MissionParams
from offboard.runtime.runner import FlightRunner
from tests.runtime.fake_link import FakeLink

CFG = load_config(None, autopilot="ardupilot")
TARGET = (0.0, 0.0, 0.0)


def _fly_fake(send_truth: bool, pose_source: str | None, drift_m_s: float = 0.1):
    """A hovering fake vehicle whose estimate drifts north at drift_m_s from its truth; the
    goal is its true position, so by truth the servo has converged, by the estimate not."""
    goal = (0.0, 0.0, -3.0)
    link = FakeLink(pos_ned_m=goal, estimate_drift_m_s=drift_m_s, send_truth=send_truth)
    points = [tuple(t + p for t, p in zip(TARGET, pt)) for pt in CFG.target.points_m]
    cam = CameraPose(link, points, 179.0, (0.0, 0.0, 0.0), source=pose_source)
    mission = Mission(CFG, link, MissionParams(takeoff_alt_m=None, servo_duration_s=12.0))
    clock = SimClock()
    runner = FlightRunner(mission, link, clock, bearings=cam, truth=cam.judge, truth_label=cam.label,
                          goal_ned_m=goal, linger_s=0.0)
    return runner.run_lockstep(lambda dt: clock.advance(dt), CFG.control.rate_hz, 40.0)


@pytest.mark.unit
def test_estimate_drifting_from_truth_is_judged_by_truth():
    r = _fly_fake(send_truth=True, pose_source="estimate")
    s = r.to_json()
    assert s["position_source"] == "sim-truth"
    assert s["final_error_m"] is not None and s["final_error_m"] < 0.05
    assert s["estimate_error_m"] > 0.3   # 0.1 m/s for the servo's seconds
    assert r.outcome == "converged", s["message"]


@pytest.mark.unit
def test_without_truth_the_verdict_is_the_estimates():
    r = _fly_fake(send_truth=False, pose_source="estimate")
    s = r.to_json()
    assert s["position_source"] == "estimate"
    assert s["final_error_m"] == s["estimate_error_m"] and s["final_error_m"] > 0.3
    assert r.outcome == "timeout"
    from offboard.runtime.report import outcome_text

    assert outcome_text({"outcome": "converged", "position_source": "estimate"}) == "converged (by the estimate)"
    assert outcome_text({"outcome": "converged", "position_source": "anchored"}) == "converged (by the estimate)"
    assert outcome_text({"outcome": "converged", "position_source": "sim-truth"}) == "converged"


@pytest.mark.unit
def test_camera_pose_default_is_truth_when_sent_else_anchored():
    from offboard.types import Observation, TruthSample

    class L:
        truth = None

    link = L()
    cam = CameraPose(link, [(0.0, 0.0, 0.0)], 90.0, (0.0, 0.0, 0.0))
    obs = Observation(1.0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None, (0.5, 0.0, -3.0), None, 10.0)
    assert cam.pose_for(obs)[0] == (0.5, 0.0, -3.0) and cam.label() == "anchored"
    link.truth = TruthSample(1.0, 10.0, (0.0, 0.0, -3.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    assert cam.pose_for(obs)[0] == (0.0, 0.0, -3.0) and cam.label() == "sim-truth"
    assert cam.bearings(obs) == ((0.0, 0.0, 1.0),)   # straight down from 3 m above it
    link.truth = TruthSample(1.0, 9.0, (0.0, 0.0, -3.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))  # 1 s old
    assert cam.pose_for(obs)[0] == pytest.approx((0.5, 0.0, -3.0))
    with pytest.raises(ValueError):
        CameraPose(link, [], 90.0, (0.0, 0.0, 0.0), source="gps")


@pytest.mark.lockstep
@pytest.mark.xdist_group("default-sim-flight")  # one worker flies the session's flight (tests/conftest.py)
def test_sim_lockstep_is_judged_by_sim_truth(default_sim_flight):
    """`offboard sim` in lockstep: the SITL's estimate wanders like a GPS (+-0.6 m) while the
    true vehicle sits on the goal: judged by truth, the estimate's error reported beside."""
    rc, s, _ = default_sim_flight  # `offboard sim --no-log --json F`, flown once (tests/conftest.py)
    assert rc == 0
    assert s["position_source"] == "sim-truth" and s["outcome"] == "converged"
    assert s["final_error_m"] < 0.05 and s["estimate_error_m"] is not None
