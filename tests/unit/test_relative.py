"""The target-relative velocity filter (offboard/control/relative.py) on synthetic data."""

import math
import random

import pytest

from offboard.control.relative import RelativeEstimator, RelativeParams, position_fix

pytestmark = pytest.mark.unit

POINTS = ((0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0))
LEVEL = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
G = 9.80665


def _bearings(pos, rng=None, noise=0.0):
    out = []
    for P in POINTS:
        d = [P[k] - pos[k] + (rng.gauss(0.0, noise) if rng else 0.0) for k in range(3)]
        n = math.sqrt(sum(x * x for x in d))
        out.append(tuple(x / n for x in d))
    return tuple(out)


def test_position_fix_is_the_camera_position():
    pos = (0.3, -0.7, -2.1)
    fix = position_fix(LEVEL, _bearings(pos), POINTS)
    assert fix == pytest.approx(pos, abs=1e-9)
    assert position_fix(LEVEL, (None, None, None, _bearings(pos)[3]), POINTS) is None   # one bearing


def _fly(mode, bias=(0.3, -0.2, 0.1), seconds=20.0, hz=100.0, imu_until=None, jump_at=None, seed=1):
    """Constant-velocity truth, noisy bearings, a biased noisy autopilot velocity."""
    rng = random.Random(seed)
    est = RelativeEstimator(RelativeParams(mode=mode), POINTS)
    v = (0.2, -0.1, 0.05)
    errs = []
    for k in range(int(seconds * hz)):
        t = k / hz
        pos = (1.0 + v[0] * t, -0.5 + v[1] * t, -2.5 + v[2] * t)
        acc = None if imu_until is not None and t > imu_until else \
            (rng.gauss(0, 0.3), rng.gauss(0, 0.3), -G + rng.gauss(0, 0.3))
        b = _bearings(pos, rng, 0.005)
        if jump_at is not None and abs(t - jump_at) < 0.05:
            b = tuple((-x, y, z) for x, y, z in b)         # a detector that flips the image
        vel_ap = tuple(v[i] + bias[i] + rng.gauss(0, 0.05) for i in range(3))
        est.update(t, LEVEL, acc, b, vel_ap)
        errs.append(math.dist(est.velocity(vel_ap), v))
    return est, errs


def test_fused_removes_the_autopilot_velocity_bias():
    est, errs = _fly("fused")
    assert sorted(errs[-500:])[450] < 0.08            # p90, vs the 0.37 m/s bias it is given
    assert [x[2] for x in est.x] == pytest.approx((0.3, -0.2, 0.1), abs=0.08)


def test_vision_alone_finds_the_velocity():
    _, errs = _fly("vision")
    assert sorted(errs[-500:])[250] < 0.1


def test_bad_input_stays_finite_and_bounded():
    est, errs = _fly("fused", imu_until=5.0, jump_at=10.0)   # IMU stops, bearings jump
    assert all(math.isfinite(e) for e in errs) and max(errs) < 1.0
    assert sorted(errs[-300:])[150] < 0.1             # median, on bearings and the biased velocity
    for bad in (None, (None,) * 4, ((float("nan"),) * 3,) * 4, ((0.0, 0.0, 0.0),) * 4):
        est.update(30.0, LEVEL, (float("nan"),) * 3, bad, (float("inf"),) * 3)
        assert all(map(math.isfinite, est.velocity((0.0, 0.0, 0.0))))
    est.update(float("nan"), LEVEL, None, None, (0.0, 0.0, 0.0))
    assert all(map(math.isfinite, est.velocity((0.0, 0.0, 0.0))))
