"""Steady wind on the calibrated SITL flavours: the disturbance estimate removes the offset
the drag leaves (offboard/control/ESTIMATOR.md section 3); without it the law settles off."""

import pytest

from offboard.config import load_config
from sitl.harness.missions import fly_mission

# no xdist group: each flight is its own (nothing cached), so the workers share them out
pytestmark = pytest.mark.lockstep

BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}
WIND = (3.0, 0.0, 0.0)   # m/s, NED


def _fly(autopilot: str, disturbance: bool, **sim):
    cfg = load_config(autopilot=autopilot).replace(estimator={"disturbance": disturbance})
    return fly_mission(cfg, autopilot, duration_s=60.0, watch_s=0.0, wind_ned_m_s=WIND, **BOOT[autopilot], **sim).summary


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_steady_3_m_s_wind_converges_below_5_cm_with_the_estimate(autopilot):
    s = _fly(autopilot, True)
    assert s["outcome"] == "converged", s["message"]
    assert s["final_error_m"] < 0.05 and s["peak_tilt_deg"] < 30.0


def test_without_the_estimate_the_wind_leaves_px4_off():
    s = _fly("px4", False)
    assert s["outcome"] != "converged" and s["final_error_m"] > 0.1


def test_steady_3_m_s_wind_converges_below_5_cm_on_the_recorded_px4_estimate():
    """With PX4's recorded velocity and heading errors in its estimate (the law flies on its own
    velocity estimate, `[estimator] velocity = "vision"`), judged by truth."""
    s = _fly("px4", True, estimate_errors="recorded")
    assert s["outcome"] == "converged", s["message"]
    assert s["final_error_m"] < 0.05 and s["peak_tilt_deg"] < 30.0
