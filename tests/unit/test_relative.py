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


def _fly_delayed(with_capture, accel=(0.5, -0.3, 0.2), latency_s=0.1, frame_hz=30.0, hz=100.0, seconds=6.0):
    """Constant-acceleration truth, an exact IMU, frames exposed at frame_hz that arrive
    latency_s later (NED bearings of the exposure), fused at their capture time or, without
    it, as bearings of the observation's time."""
    est = RelativeEstimator(RelativeParams(mode="vision", vision_noise_m=0.01), POINTS)

    def pos(t):
        return tuple((1.0, -0.5, -2.5)[i] + 0.5 * accel[i] * t * t for i in range(3))
    acc_frd = (accel[0], accel[1], accel[2] - G)           # specific force, level vehicle
    errs, frames = [], set()
    for k in range(int(seconds * hz)):
        t = k / hz
        t_cap = math.floor((t - latency_s) * frame_hz + 1e-9) / frame_hz   # newest frame delivered by t
        if t_cap < 0.0:
            continue
        b = _bearings(pos(t_cap))
        frames.add(t_cap)
        est.update(t, LEVEL, acc_frd, b, (0.0, 0.0, 0.0), (t_cap, b) if with_capture else None)
        errs.append(math.dist(est.velocity((0.0, 0.0, 0.0)), tuple(a * t for a in accel)))
    return est, errs, frames


def test_a_late_frame_is_fused_at_its_capture_time_once():
    est, errs, frames = _fly_delayed(True)
    assert est.fixes == len(frames) - 1                 # every frame once (the first starts the filter)
    assert max(errs[-100:]) < 0.005                     # the velocity now, not of the frame
    _, late, _ = _fly_delayed(False)
    # fused as if of now, the fix lags by the latency: the velocity errs by about |a| x latency
    lag_error = math.hypot(0.5, -0.3, 0.2) * 0.1
    assert sorted(late[-100:])[50] > 0.5 * lag_error and max(errs[-100:]) < 0.1 * lag_error
