"""Bumpless engagement (DERIVATION.md section 9): in the first second of servo the true roll and
pitch rates stay below 0.5 rad/s and the thrust sent within 0.1 of the controller's hover
throttle, on both flavours, from every start of the flavour table, with the hover parameter
-10 %, 0 and +10 % off. The same law without the blend (engage_blend_s = 0) does not: that is
what the blend removes."""

import math

import pytest

from offboard.config import load_config
from sitl.harness.missions import GRID_STARTS, STANDARD_START, fly_servo_rates

# no xdist group: every flight here is its own (nothing cached), so the workers share them out
pytestmark = pytest.mark.lockstep

STARTS = [STANDARD_START] + GRID_STARTS
BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}
# the start whose takeoff loses the target before the servo with the hover parameter +10 %
# (tests/closed_loop/test_flavours.py: LOST_BEFORE_SERVO): no servo, nothing to judge
NO_SERVO = {("ardupilot", 0.10, GRID_STARTS[9])}


def _first_second(cfg, autopilot: str, start, hover_error: float) -> tuple[float, float] | None:
    """(peak |roll, pitch rate| rad/s, peak |thrust - hover|) over the first second, or None."""
    rec = fly_servo_rates(cfg, start, 1.5, autopilot, hover_error=hover_error, **BOOT[autopilot])
    first = [k for k, t in enumerate(rec["t"]) if t <= 1.0]
    if not first:
        return None
    rate = max(math.hypot(rec["p"][k], rec["q"][k]) for k in first)
    thrust = max(abs(rec["thrust"][k] - rec["hover"][k]) for k in first)
    return rate, thrust


@pytest.mark.slow  # 78 short missions: one test per start, so the workers share them out
@pytest.mark.parametrize("start", STARTS, ids=lambda s: "{:+.2f},{:+.2f},{:+.2f}".format(*s))
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_no_jolt_at_engagement_from_any_start(autopilot, start):
    cfg = load_config(autopilot=autopilot)
    assert cfg.control.engage_blend_s > 0.0
    for h in (-0.10, 0.0, 0.10):
        got = _first_second(cfg, autopilot, start, h)
        if (autopilot, h, start) in NO_SERVO:
            continue
        assert got is not None, f"{autopilot} {start} {h:+.0%}: no servo"
        rate, thrust = got
        assert rate < 0.5 and thrust < 0.1, f"{autopilot} {start} hover {h:+.0%}: rate {rate:.2f}, thrust {thrust:.3f}"


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_without_the_blend_the_standard_start_jolts(autopilot):
    cfg = load_config(autopilot=autopilot).replace(control={"engage_blend_s": 0.0})
    rate, _ = _first_second(cfg, autopilot, STANDARD_START, 0.0)
    assert rate > 1.0
