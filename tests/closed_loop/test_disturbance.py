"""Integral action the Lyapunov way (offboard/control/ESTIMATOR.md section 3): a constant NED
force on the paper's torque-level vehicle, the augmented function L_a, the gain check's bounds."""

import math

import pytest

from offboard.config import load_config
from offboard.control.backstepping import LawGains, centroid_error, law
from offboard.control.disturbance import DisturbanceEstimator, DisturbanceParams
from offboard.control.gains import check_gains
from offboard.frames import mat_t_vec, quat_to_rot
from sitl.camera import SimCamera
from sitl.dynamics import BodyParams, RigidBody

pytestmark = pytest.mark.lockstep

CFG = load_config()
WIND_N = (0.6, -0.4, 0.3)   # a steady force (N, NED): wind drag plus a thrust-model error


def _fly_torque(estimate: bool, duration_s: float = 90.0, hz: float = 500.0, rate: float | None = None):
    """The law applied as angular accelerations and the exact thrust extension, with the force
    WIND_N on the body; returns (position errors, L_a per step, final d_hat)."""
    g = CFG.gains
    m = CFG.vehicle.mass_kg
    gains = LawGains(m, g.k1, g.k2, g.k3, g.k4)
    gamma = rate if rate is not None else CFG.estimator.disturbance_rate
    dist = DisturbanceEstimator(DisturbanceParams(True, gamma, 3.0), m, g.k1, g.k2, g.k3)
    body = RigidBody(BodyParams(mass_kg=m, inertia_kg_m2=(0.01, 0.01, 0.02)), pos_ned_m=(1.5, -1.0, -3.0))
    cam = SimCamera(CFG.target.points_m, CFG.camera.mount_rpy_deg, 360.0, 0.0, 0)
    from offboard.control.controller import Controller
    ctl = Controller(CFG)
    u, udot = m * body.params.gravity_m_s2, 0.0
    dt = 1.0 / hz
    errs, La = [], []
    for _ in range(int(duration_s * hz)):
        R = quat_to_rot(body.q_wxyz)
        d1 = centroid_error(R, cam.observe(body.pos_ned_m, body.q_wxyz), ctl.weights, ctl.sstar_ned)
        V = mat_t_vec(R, body.vel_ned_m_s)
        if estimate:
            out = law(gains, R, body.rate_frd_rad_s, V, dist.shifted_delta1(R, d1), u, udot)
            w1, w2, v, _, _, L = dist.finish(R, dt, u, out.w1, out.w2, out.v, out.delta1, out.delta2,
                                             out.delta3, out.delta4)
        else:
            out = law(gains, R, body.rate_frd_rad_s, V, d1, u, udot)
            w1, w2, v, L = out.w1, out.w2, out.v, out.L
        dh = dist.d_hat_ned_n if estimate else (0.0, 0.0, 0.0)
        La.append(L + sum((a - b) ** 2 for a, b in zip(WIND_N, dh)) / (2.0 * gamma))
        errs.append(math.dist(body.pos_ned_m, CFG.desired.position_m))
        p, q, r = body.rate_frd_rad_s
        torque = (0.01 * w1 - (q * 0.02 * r - r * 0.01 * q), 0.01 * w2 - (r * 0.01 * p - p * 0.02 * r),
                  0.02 * (-r) - (p * 0.01 * q - q * 0.01 * p))
        body.step(dt, u + udot * dt / 2 + v * dt * dt / 6, torque, WIND_N)
        u += udot * dt + 0.5 * v * dt * dt
        udot += v * dt
    return errs, La, dist.d_hat_ned_n


def test_La_decreases_on_every_step_and_the_position_converges_under_a_steady_force():
    errs, La, d_hat = _fly_torque(estimate=True)
    worst = max((b - a) / a for a, b in zip(La, La[1:]))
    assert worst < 0.0, f"L_a increased by {worst:.2e}"
    assert errs[-1] < 0.01
    assert math.dist(d_hat, WIND_N) < 0.02


def test_without_the_estimate_the_same_force_leaves_it_off():
    errs, _, _ = _fly_torque(estimate=False, duration_s=40.0)
    assert errs[-1] > 0.05
    assert abs(errs[-1] - errs[-500]) < 1e-3          # settled there, not still moving


def test_projection_keeps_the_estimate_in_its_ball():
    d = DisturbanceEstimator(DisturbanceParams(True, 5.0, 1.0), 1.0, 1.0, 2.5, 16.0)
    R = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    for _ in range(1000):
        d.shifted_delta1(R, (0.0, 0.0, 0.0))
        w1, w2, v, *_ = d.finish(R, 0.01, 9.8, 0.0, 0.0, 0.0, (0.0,) * 3, (50.0, -20.0, 5.0), (1.0,) * 3, (1.0,) * 3)
        assert all(map(math.isfinite, (w1, w2, v)))
    assert math.hypot(*d.d_hat_ned_n) <= 1.0 + 1e-12
    assert math.hypot(*d.d_hat_ned_n) == pytest.approx(1.0)
    d.finish(R, 0.01, 9.8, 0.0, 0.0, 0.0, (0.0,) * 3, (float("nan"),) * 3, (1.0,) * 3, (1.0,) * 3)
    assert all(map(math.isfinite, d.d_hat_ned_n))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_check_gains_bounds_the_adaptation_rate(autopilot):
    cfg = load_config(autopilot=autopilot)
    ok = check_gains(cfg)
    assert cfg.estimator.disturbance    # on by default
    assert ok.ok and ok.adaptation_ok
    limit = min(ok.disturbance_rate_lyapunov, ok.disturbance_rate_timescale)
    bad = check_gains(cfg.replace(estimator={"disturbance": True, "disturbance_rate": 1.5 * limit}))
    assert not bad.ok and any("disturbance_rate" in f for f in bad.failures())
    # off: the bound is not the checker's business
    assert check_gains(cfg.replace(estimator={"disturbance": False, "disturbance_rate": 50.0})).ok


def test_the_lyapunov_bound_is_where_L_a_stops_decreasing():
    """An independent look at the bisected bound: on the torque-level flight, a rate well
    above the bound lets L_a increase somewhere; the default stays below it (test above)."""
    bound = check_gains(CFG.replace(estimator={"disturbance": True})).disturbance_rate_lyapunov
    _, La, _ = _fly_torque(estimate=True, duration_s=20.0, rate=min(40.0 * bound, 90.0))
    assert max((b - a) / a for a, b in zip(La, La[1:])) > 0.0
