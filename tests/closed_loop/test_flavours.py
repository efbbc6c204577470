"""Issue 4 on the calibrated SITL flavours (lag, overshoot, noise, thrust curve, hover gap):
the shipped presets converge from a grid of starts, with the hover parameter further off,
and the direct implementation of the law fails the way the sysid README recorded."""

import pytest

from offboard.config import load_config
from sitl.harness.missions import GRID_STARTS, STANDARD_START, fly_mission

FLAVOURS = ("px4", "ardupilot")
STARTS = [STANDARD_START] + GRID_STARTS


pytestmark = pytest.mark.lockstep

# Starts where the hover parameter 10 % off loses the target before the servo begins: taking off
# to 0.5 m at 1.25 m lateral puts the target at the edge of the camera's view, and the
# prestream's hover setpoints (the runtime's, on the autopilot's parameter) let the vehicle sink
# out of view before engagement. Not the servo's doing; asserted so that a fix shows up here.
LOST_BEFORE_SERVO = {("ardupilot", 0.10, GRID_STARTS[9])}


def _check(res):
    s = res.summary
    assert s["outcome"] == "converged", s["message"]
    assert s["final_error_m"] < 0.05
    assert s["peak_tilt_deg"] < 30.0
    assert abs(res.height_error_m) < 0.05
    assert s["settle_time_s"] is not None and s["settle_time_s"] < 20.0


@pytest.mark.parametrize("autopilot", FLAVOURS)
def test_preset_converges_from_every_start(autopilot, capsys):
    cfg = load_config(autopilot=autopilot)
    assert len(STARTS) >= 13
    rows = []
    for start in STARTS:
        res = fly_mission(cfg, autopilot, start)
        rows.append((start, res.summary["settle_time_s"], res.summary["peak_tilt_deg"], res.height_error_m))
        _check(res)
    with capsys.disabled():  # the settle time per start, reported
        print(f"\n{autopilot}: start N,E,D -> settle s, peak tilt deg, height error m")
        for start, settle, tilt, dz in rows:
            print(f"  {start[0]:+5.2f},{start[1]:+5.2f},{start[2]:+5.2f} -> {settle:5.2f}, {tilt:4.1f}, {dz:+.3f}")


@pytest.mark.slow  # 52 missions, ~35 s of CPU
@pytest.mark.parametrize("autopilot", FLAVOURS)
@pytest.mark.parametrize("hover_error", [-0.10, 0.10])
def test_every_start_with_the_hover_parameter_10pct_off(autopilot, hover_error):
    """Converged (< 5 cm, settled < 20 s) and peak tilt < 30 deg from every start with the
    hover parameter 10 % off either way."""
    cfg = load_config(autopilot=autopilot)
    for start in STARTS:
        res = fly_mission(cfg, autopilot, start, hover_error=hover_error)
        assert res.summary["peak_tilt_deg"] < 30.0, (start, res.summary["peak_tilt_deg"])
        if (autopilot, hover_error, start) in LOST_BEFORE_SERVO:
            assert res.summary["outcome"] == "hold:target-lost", res.summary["outcome"]
            continue
        _check(res)


def _direct_implementation():
    """What sysid/README.md flew: centroid, gains (1, 2.5, 12, 16), rate = measured + 0.05 s
    x w, thrust linear in the hover parameter, 100 Hz, no estimation."""
    return load_config().replace(gains={"feature": "centroid", "k1": 1.0, "k2": 2.5, "k3": 12.0, "k4": 16.0},
                                 control={"rate_mapping": "lead", "lead_s": 0.05},
                                 estimator={"imu": False, "adaptive": False})


def test_direct_implementation_drifts_up_on_ardupilot_as_recorded():
    # recorded: lateral error 3 cm within 10 s, height drifting metres above the goal
    res = fly_mission(_direct_implementation(), "ardupilot", duration_s=40.0)
    assert res.above_goal_m > 1.0
    assert res.summary["outcome"] != "converged"


def test_direct_implementation_does_not_settle_on_px4():
    # recorded: lateral oscillation through PX4's slower loop, height drifting up as well
    res = fly_mission(_direct_implementation(), "px4", duration_s=40.0)
    assert res.summary["outcome"] != "converged"
    assert res.above_goal_m > 0.2
