"""The thrust-model estimators and the claims of offboard/control/ESTIMATOR.md."""

import math
import random

import pytest

from offboard.config import load_config
from offboard.control.estimator import EstimatorParams, ThrustEstimator
from sitl.harness.ideal import IdealLoop

pytestmark = pytest.mark.lockstep

CFG = load_config()


@pytest.mark.parametrize("true_hover", [0.45, 0.55])
def test_adaptive_term_keeps_La_decreasing_and_removes_a_10pct_hover_error(true_hover):
    cfg = CFG.replace(estimator={"imu": False, "adaptive": True, "gamma": 2.0})
    loop = IdealLoop(cfg, model="torque", control_hz=500, physics_hz=500, camera_fov_deg=360,
                     hover_param_norm=0.5, true_hover_norm=true_hover)
    tr = loop.run(60.0)
    worst = max((b - a) / a for a, b in zip(loop.La, loop.La[1:]) if a > 1e-12)
    assert worst < 0.0, f"L_a increased by {worst:.2e}"
    assert tr.pos_err_m[-1] < 0.01
    assert loop.controller.estimator.hover_norm == pytest.approx(true_hover, abs=1e-3)


def test_without_the_update_the_same_error_settles_metres_away():
    cfg = CFG.replace(estimator={"imu": False, "adaptive": False, "gamma": 2.0})
    loop = IdealLoop(cfg, model="torque", control_hz=500, physics_hz=500, camera_fov_deg=360,
                     hover_param_norm=0.5, true_hover_norm=0.45)
    tr = loop.run(60.0)
    assert tr.pos_err_m[-1] > 1.0
    assert max((b - a) / a for a, b in zip(loop.La, loop.La[1:])) > 0.0


def _rate_loop(imu: bool, adaptive: bool, blend_s: float | None = None, **est) -> IdealLoop:
    # hovers at 0.476 under MPC_THR_HOVER 0.50 (PX4), slope 11 m/s^2 per unit (the sysid
    # README's figure; the linear-through-zero seed says 19.6)
    # the thrust estimators alone: the disturbance term (on by default) would take up the
    # thrust model's error as a vertical force and hide what these tests look at
    cfg = CFG.replace(estimator={"imu": imu, "adaptive": adaptive, "disturbance": False, **est},
                      control={"engage_blend_s": CFG.control.engage_blend_s if blend_s is None else blend_s})
    return IdealLoop(cfg, model="rate", control_hz=100, hover_param_norm=0.5,
                     true_hover_norm=0.476, true_slope_m_s2=11.0, imu=True)


@pytest.mark.parametrize("noise, slope_found", [(0.5, True), (5.0, False)])
def test_imu_estimator_finds_the_curve_and_the_loop_converges(noise, slope_found):
    # a clean IMU (0.5 m/s^2 assumed) identifies the slope too; the default, which assumes
    # PX4's noisy accelerometer, trusts it less and only the hover point is sure to converge.
    # The slope needs throttle away from hover: the engagement with the whole offset at once
    # gives it (the blend's gentle start leaves the slope near its seed: not observable)
    loop = _rate_loop(imu=True, adaptive=False, accel_noise_m_s2=noise, blend_s=0.0)
    tr = loop.run(40.0)
    est = loop.controller.estimator
    assert est.hover_norm == pytest.approx(0.476, abs=0.003)
    assert (est.slope_m_s2 == pytest.approx(11.0, rel=0.15)) == slope_found
    assert tr.pos_err_m[-1] < 0.05 and abs(tr.pos_ned_m[-1][2] - CFG.desired.position_m[2]) < 0.05


def test_without_estimation_the_height_settles_far_off():
    tr = _rate_loop(imu=False, adaptive=False).run(40.0)
    assert abs(tr.pos_ned_m[-1][2] - CFG.desired.position_m[2]) > 1.0


def test_imu_estimator_under_px4_like_noise_and_bounds():
    rng = random.Random(1)
    est = ThrustEstimator(0.5, 1.0, EstimatorParams(accel_noise_m_s2=1.0))
    g, h_true, s_true = 9.80665, 0.476, 11.0
    t, x = 0.0, 0.5
    for i in range(500):  # 10 s at 50 Hz, throttle wandering +-0.03 around hover
        t += 0.02
        x = 0.476 + 0.03 * math.sin(0.7 * t)
        acc_z = -(g + s_true * (est.x_eff - h_true)) + rng.gauss(0, 1.0)
        est.update_imu(t, x, acc_z)
    assert est.hover_norm == pytest.approx(h_true, abs=0.01)
    assert est.hover_sigma < 0.01
    est.update_imu(t + 0.02, float("nan"), -9.8)  # ignored, no exception
    for _ in range(100):
        est.update_adaptive(0.01, 1e6, 1.0)
    assert est.h_adapt == pytest.approx(est.p.adaptive_max)
    assert 0.05 <= est.hover_norm <= 0.95


@pytest.mark.parametrize("autopilot, accel_noise", [("px4", 1.0), ("ardupilot", 0.003)])
def test_imu_estimator_is_faster_than_the_slowest_servo_mode(autopilot, accel_noise):
    """The time-scale separation ESTIMATOR.md relies on: the hover error of the IMU estimate
    falls to 1/e at least 3x faster than the slowest closed-loop mode of the preset."""
    from offboard.control.gains import check_gains

    cfg = load_config(autopilot=autopilot)
    e = cfg.estimator
    est = ThrustEstimator(cfg.vehicle.hover_thrust_norm, cfg.vehicle.mass_kg,
                          EstimatorParams(accel_noise_m_s2=e.accel_noise_m_s2, motor_tau_s=e.motor_tau_s))
    h_true = cfg.vehicle.hover_thrust_norm * 0.95          # the recorded 5 % gap
    s_true = 9.80665 / cfg.vehicle.hover_thrust_norm       # the recorded slope is near g/h
    rng = random.Random(0)
    e0, t, t_1e = abs(est.hover_norm - h_true), 0.0, None
    for _ in range(500):  # 5 s at 100 Hz, throttle near hover
        t += 0.01
        x = h_true + 0.01 * math.sin(3.0 * t)
        est.update_imu(t, x, -(9.80665 + s_true * (est.x_eff - h_true)) + rng.gauss(0.0, accel_noise))
        if t_1e is None and abs(est.hover_norm - h_true) < e0 / math.e:
            t_1e = t
    slowest_tau_s = 1.0 / check_gains(cfg).slowest_mode_1_s
    assert t_1e is not None and t_1e < slowest_tau_s / 3.0, (t_1e, slowest_tau_s)
    assert abs(est.hover_norm - h_true) < 0.005
