"""Each flavour reproduces its recorded autopilot (sitl/data/sysid) within the issue's tolerances."""

import pytest

from sitl import calibration as cal


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_flavour_reproduces_recording(autopilot):
    rec = cal.load_recording(autopilot)
    # the recordings were made on an autopilot that already had its position: no boot wait
    sim = cal.simulate(autopilot, seed=0, rec=rec, boot_position_delay_s=0.0)
    rows = cal.compare(cal.figures(rec), cal.figures(sim))
    keys = {k for k, *_ in rows}
    for need in ("roll.t50_s", "roll.t90_s", "roll.overshoot", "pitch.t50_s", "yaw.t50_s",
                 "thrust_gain", "hover_throttle", "gyro_r", "acc_z"):
        assert need in keys
    bad = [(k, round(a, 4), round(b, 4)) for k, a, b, ok in rows if not ok]
    assert not bad, f"outside tolerance: {bad}"


def test_recorded_figures_are_computed_from_the_data():
    px4 = cal.figures(cal.load_recording("px4"))
    ap = cal.figures(cal.load_recording("ardupilot"))
    assert px4["roll.t50_s"] > 1.5 * ap["roll.t50_s"]        # PX4's loop is the slower one
    assert px4["gyro_r"] > 20 * ap["gyro_r"]                  # and its gyro the noisy one
    assert 0.47 < px4["hover_throttle"] < 0.48 and 0.36 < ap["hover_throttle"] < 0.37
