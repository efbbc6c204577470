"""The wire gate on commands it cannot read: any rate that is not three numbers, or a thrust
that is not a number, becomes the level hold (and counts as changed); readable numbers of any
type (ints, numpy, lists) are gated like floats."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.config import load_config
from offboard.safety.envelope import clamp_to_envelope, command_in_envelope, level_hold_command
from offboard.types import Command, Observation

pytestmark = pytest.mark.unit

LIMITS = load_config(autopilot="px4").limits
a = math.radians(20.0) / 2   # rolled 20 deg right
ROLLED = Observation(1.0, (math.cos(a), math.sin(a), 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.mark.parametrize("rate,thrust", [((0.1, 0.2), 0.5), ((0.1, 0.2, 0.3, 0.4), 0.5), ("abc", 0.5), (None, 0.5),
                                         (7, 0.5), (("x", 0.0, 0.0), 0.5), ((0.0, 0.0, 0.0), "half"),
                                         ((0.0, 0.0, 0.0), None), ((math.nan, 0.0, 0.0), 0.5), ((0.0, 0.0, 0.0), math.inf)])
@pytest.mark.parametrize("obs", [ROLLED, None])
def test_an_unreadable_or_non_finite_command_becomes_the_level_hold(rate, thrust, obs):
    out, changed = clamp_to_envelope(Command(1.0, rate, thrust), obs, LIMITS, 0.45)
    assert changed and out == level_hold_command(obs, 0.45, LIMITS)
    assert command_in_envelope(out, LIMITS)
    if obs is ROLLED:
        assert out.rate_frd_rad_s[0] < 0.0 and out.rate_frd_rad_s[1:] == (0.0, 0.0)   # rolls back, level
    else:
        assert out.rate_frd_rad_s == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("rate", [(0, 1, 0), [0.0, 1.0, 0.0], np.array([0.0, 1.0, 0.0]), (np.float32(0.0), np.float64(1.0), 0)])
def test_readable_numbers_of_any_type_pass_unchanged_inside_the_envelope(rate):
    cmd = Command(1.0, rate, 0.5)
    out, changed = clamp_to_envelope(cmd, ROLLED, LIMITS, 0.45)
    assert not changed and out is cmd


def test_readable_numbers_outside_the_envelope_are_clipped_as_floats():
    out, changed = clamp_to_envelope(Command(1.0, [0, 0, 5], 2), None, LIMITS, 0.45)
    assert changed and command_in_envelope(out, LIMITS)
    assert all(type(c) is float for c in out.rate_frd_rad_s) and type(out.thrust_norm) is float
    assert out.rate_frd_rad_s[2] == pytest.approx(LIMITS.max_yaw_rate_rad_s, rel=1e-5)
    assert out.thrust_norm == pytest.approx(LIMITS.thrust_max_norm, rel=1e-5)


@pytest.mark.parametrize("hover", [math.nan, math.inf, None, "0.4"])
def test_the_level_hold_with_an_unusable_hover_thrust_is_mid_throttle(hover):
    cmd = level_hold_command(None, hover, LIMITS)
    assert cmd.thrust_norm == 0.5 and cmd.rate_frd_rad_s == (0.0, 0.0, 0.0) and cmd.t_s == 0.0
