"""Flight metrics against closed forms: the tilt of a known rotation, peaks, the lowest
altitude and the settle time over a constructed track."""

from __future__ import annotations

import math

import pytest

from offboard.frames import euler_to_quat
from offboard.runtime.report import SETTLE_TOL_M, Metrics, tilt_deg

pytestmark = pytest.mark.unit


@pytest.mark.parametrize("roll,pitch,yaw", [(0.0, 0.0, 0.0), (20.0, 0.0, 1.0), (0.0, -35.0, 2.0), (179.0, 0.0, 0.0),
                                            (0.0, 90.0, -1.0)])
def test_tilt_of_a_rotation_about_one_horizontal_axis_is_its_angle(roll, pitch, yaw):
    q = euler_to_quat(math.radians(roll), math.radians(pitch), yaw)
    assert tilt_deg(q) == pytest.approx(abs(roll) + abs(pitch), abs=1e-6)


def test_tilt_at_the_ends_and_of_a_nan_attitude():
    assert tilt_deg((0.0, 1.0, 0.0, 0.0)) == 180.0                       # upside down
    assert tilt_deg((1.0, 1e-9, 0.0, 0.0)) == pytest.approx(0.0, abs=1e-6)
    assert tilt_deg((0.0, 0.7072, 0.7072, 0.0)) == 180.0               # |q| > 1: c < -1, clamped
    assert tilt_deg((math.nan, math.nan, 0.0, 0.0)) == 0.0


def test_metrics_over_a_constructed_track():
    m = Metrics((0.0, 0.0, -2.0))
    level, tilted = (1.0, 0.0, 0.0, 0.0), euler_to_quat(math.radians(30.0), 0.0, 0.0)
    m.update(0.0, (3.0, 4.0, -2.0), tilted, in_servo=False)            # before servo: peaks, no settle
    assert m.error_m == 5.0 and m.peak_tilt_deg == pytest.approx(30.0) and m.peak_tilt_servo_deg == 0.0
    assert m.min_altitude_m == 2.0 and m.final_error_m is None and m.settle_time_s is None
    m.update(1.0, (0.0, 0.0, -1.0), euler_to_quat(0.0, math.radians(10.0), 0.0), in_servo=True)
    m.update(2.0, (0.0, 0.0, -2.0 + SETTLE_TOL_M / 2), level, in_servo=True)
    m.update(3.0, (0.0, 0.0, math.nan), None, in_servo=True)          # a NaN altitude is not the lowest
    assert m.min_altitude_m == 1.0
    assert m.peak_tilt_deg == pytest.approx(30.0) and m.peak_tilt_servo_deg == pytest.approx(10.0)
    m.update(4.0, (0.0, 0.01, -2.0), level, in_servo=True)
    assert m.settle_time_s == 1.0 and m.servo_s == 4.0 and m.below_since_s == 2.0
    m.update(5.0, (0.0, 0.0, -2.0 - 2 * SETTLE_TOL_M), level, in_servo=True)   # outside again
    assert m.settle_time_s is None and m.last_violation_s == 5.0
    m.update(6.0, (0.0, 0.0, -2.0), level, in_servo=True)
    assert m.settle_time_s == 5.0 and m.final_error_m == 0.0


def test_a_track_never_outside_the_tolerance_settles_at_zero():
    m = Metrics((0.0, 0.0, -2.0))
    for t in range(3):
        m.update(float(t), (0.0, 0.0, -2.0), (1.0, 0.0, 0.0, 0.0), in_servo=True)
    assert m.settle_time_s == 0.0


def test_velocity_errors_quantiles_of_a_constructed_sample():
    """median and p90 are the sorted sample at floor(p n); the error is the NED vector norm."""
    from offboard.runtime.report import VelocityErrors

    ve = VelocityErrors()
    assert ve.summary() is None
    for k in range(10):   # errors 0.3 k along a (1, 2, 2) / 3 direction: norm 0.3 k
        ve.update((0.1 * k, 0.2 * k, 0.2 * k - 1.0), (0.0, 0.0, -1.0))
    ve.update((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))                  # a non-finite one is not counted
    assert ve.summary() == {"median": pytest.approx(1.5), "p90": pytest.approx(2.7)}
