"""The law on the target-relative velocity filter (offboard/control/relative.py), on the SITL."""

import pytest

from offboard.config import load_config
from sitl.harness.missions import fly_mission

# no xdist group: each flight is its own (nothing cached), so the workers share them out
pytestmark = pytest.mark.lockstep

BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("mode", ["vision", "fused"])
def test_converges_on_the_filter_s_velocity(autopilot, mode):
    cfg = load_config(autopilot=autopilot).replace(estimator={"velocity": mode})
    s = fly_mission(cfg, autopilot, watch_s=0.0, **BOOT[autopilot]).summary
    assert s["outcome"] == "converged", s["message"]
    assert s["final_error_m"] < 0.05 and s["peak_tilt_deg"] < 30.0
