"""Issue 9 item 3: the real PX4's limit cycle is gone with the new design.

tests/sitl/test_frequency_limit_cycle.py shows the recalibrated PX4 flavour cycling at 1.2 Hz
on the OLD preset (k 1, 3, 4, 4, lead 0.05 s), from where the real flight engaged, as the real
PX4 did. Here the shipped preset flies the same start for the same 45 s, the servo never
ended early: it settles below 5 cm and no oscillation is left in the body rates, also with
10 ms more latency than the calibrated flavour (about the real link's jitter, which
sitl/CALIBRATION.md found enough to make the old preset cycle at the rate limit).
"""

import pytest

from offboard.config import load_config
from sitl import calibration_sweep as cs

pytestmark = pytest.mark.lockstep

START_NED_M = (-1.5, 1.0, -2.3)   # the real flight's engagement point relative to its goal
SERVO_S = 45.0


def fly(cfg, seed: int = 0, **overrides) -> dict:
    from sitl.harness.missions import fly_servo_rates

    return fly_servo_rates(cfg, START_NED_M, SERVO_S, seed=seed, **overrides)


@pytest.mark.parametrize("extra_latency_s", [0.0, 0.010])
def test_new_px4_preset_settles_where_the_old_one_cycled(extra_latency_s):
    cfg = load_config(autopilot="px4")
    rec = fly(cfg, setpoint_delay_s=0.010 + extra_latency_s)
    assert rec["t"][-1] > SERVO_S - 1.0
    late = [e for t, e in zip(rec["t"], rec["e"]) if t >= 20.0]
    assert max(late) < 0.05, max(late)
    for a in range(20, 45, 5):
        idx = [i for i, t in enumerate(rec["t"]) if a <= t < a + 5]
        t = [rec["t"][i] for i in idx]
        _, amp_roll = cs.oscillation(t, [rec["p"][i] for i in idx])
        _, amp_pitch = cs.oscillation(t, [rec["q"][i] for i in idx])
        # the old preset: 0.6-2.0 rad/s here (the real PX4 0.14-0.39); gyro-noise level is left
        assert max(amp_roll, amp_pitch) < 0.1, (a, amp_roll, amp_pitch)
