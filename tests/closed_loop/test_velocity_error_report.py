"""sim --json's velocity_estimate_error_m_s: the velocity the law used against sim truth. An
exact autopilot estimate gives (nearly) none; the recorded PX4 errors give the autopilot's
(docs/estimate-errors.md: median 0.2-0.4 m/s); the vision filter's velocity is not the autopilot's."""

import pytest

from offboard.config import load_config
from sitl.harness.missions import fly_mission

pytestmark = [pytest.mark.lockstep]


def _vel_error(velocity: str, errors: str) -> dict:
    cfg = load_config(autopilot="px4").replace(estimator={"velocity": velocity})
    return fly_mission(cfg, "px4", duration_s=15.0, watch_s=0.0, estimate_errors=errors).summary["velocity_estimate_error_m_s"]


def test_the_autopilot_s_velocity_error_is_reported_against_truth():
    exact, recorded = _vel_error("autopilot", "none"), _vel_error("autopilot", "recorded")
    assert exact["median"] < 0.02 and exact["p90"] < 0.05
    assert recorded["median"] > 0.15 and recorded["p90"] > recorded["median"]


def test_the_filter_s_velocity_is_what_is_reported():
    assert _vel_error("vision", "recorded")["median"] < 0.5 * _vel_error("autopilot", "recorded")["median"]
