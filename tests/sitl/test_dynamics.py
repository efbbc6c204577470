"""RigidBody (sitl/dynamics.py) against closed forms and invariants of rigid-body motion.

Each reference is independent of the integrator: constant-acceleration kinematics, the
exponential of a constant body rate, the torque-free symmetric top, the conservation of energy
and of the world-frame angular momentum, and the fourth-order convergence of RK4.
"""

from __future__ import annotations

import math

import pytest

from offboard.frames import euler_to_quat, quat_mul
from sitl.dynamics import BodyParams, RigidBody

G = 9.80665


def _fly(body: RigidBody, t_end_s: float, dt_s: float, thrust_n: float = 0.0,
         torque_frd_nm: tuple = (0.0, 0.0, 0.0), force_ext_ned_n: tuple = (0.0, 0.0, 0.0)) -> None:
    for _ in range(int(round(t_end_s / dt_s))):
        body.step(dt_s, thrust_n, torque_frd_nm, force_ext_ned_n)


def _rot_zyx(roll: float, pitch: float, yaw: float) -> list[list[float]]:
    """The ZYX rotation matrix body -> NED in its textbook form (not from quaternions)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), \
        math.cos(yaw), math.sin(yaw)
    return [[cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
            [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
            [-sp, sr * cp, cr * cp]]


def _close(a, b, tol: float) -> bool:
    return all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def test_free_fall_is_the_parabola():
    v0 = (1.0, -2.0, 0.5)
    b = RigidBody(pos_ned_m=(3.0, 4.0, -100.0), vel_ned_m_s=v0)
    t = 2.0
    _fly(b, t, 0.001)
    assert b.t_s == pytest.approx(t, abs=1e-9)
    # RK4 integrates a constant acceleration exactly: only rounding is left
    assert _close(b.pos_ned_m, (3.0 + v0[0] * t, 4.0 + v0[1] * t, -100.0 + v0[2] * t + 0.5 * G * t * t), 1e-9)
    assert _close(b.vel_ned_m_s, (v0[0], v0[1], v0[2] + G * t), 1e-9)
    assert b.q_wxyz == (1.0, 0.0, 0.0, 0.0) and b.rate_frd_rad_s == (0.0, 0.0, 0.0)


def test_constant_thrust_at_a_fixed_tilt_accelerates_along_minus_body_z():
    roll, pitch, yaw = 0.3, -0.2, 1.0
    m = 1.7
    f_ext = (0.4, -0.3, 0.2)
    b = RigidBody(BodyParams(mass_kg=m), pos_ned_m=(0.0, 0.0, -50.0), q_wxyz=euler_to_quat(roll, pitch, yaw))
    u = m * G / (math.cos(roll) * math.cos(pitch))      # cancels gravity vertically
    t = 1.5
    _fly(b, t, 0.002, thrust_n=u, force_ext_ned_n=f_ext)
    z = [row[2] for row in _rot_zyx(roll, pitch, yaw)]
    acc = tuple(-u / m * z[i] + f_ext[i] / m for i in range(3))
    acc = (acc[0], acc[1], acc[2] + G)
    assert abs(acc[2] - f_ext[2] / m) < 1e-12          # the tilted thrust carries the weight
    assert _close(b.vel_ned_m_s, tuple(a * t for a in acc), 1e-9)
    assert _close(b.pos_ned_m, (0.5 * acc[0] * t * t, 0.5 * acc[1] * t * t, -50.0 + 0.5 * acc[2] * t * t), 1e-9)
    # no rate, no torque: the attitude does not move
    assert _close(b.q_wxyz, euler_to_quat(roll, pitch, yaw), 1e-12)


def _spin_exact(q0: tuple, w_frd: tuple, t: float) -> tuple:
    """q(t) = q0 * exp(t w / 2) for a constant body rate w (quaternion rate 0.5 q * (0, w))."""
    wn = math.sqrt(sum(c * c for c in w_frd))
    s = math.sin(0.5 * wn * t) / wn
    return quat_mul(q0, (math.cos(0.5 * wn * t), w_frd[0] * s, w_frd[1] * s, w_frd[2] * s))


def test_constant_body_rate_of_a_spherical_body_is_the_quaternion_exponential():
    # equal inertias: no gyroscopic torque, so the body rate stays constant
    q0 = euler_to_quat(0.4, -0.3, 1.2)
    w = (1.0, -2.0, 0.5)
    b = RigidBody(BodyParams(inertia_kg_m2=(0.02, 0.02, 0.02)), q_wxyz=q0, rate_frd_rad_s=w)
    _fly(b, 2.0, 0.001)
    assert _close(b.rate_frd_rad_s, w, 1e-12)
    assert _close(b.q_wxyz, _spin_exact(q0, w, 2.0), 1e-10)
    # the same rate applied on the world side (exp * q0) is a different attitude: the test can
    # tell which side of the product the body rate belongs to
    wn = math.sqrt(sum(c * c for c in w))
    s = math.sin(wn) / wn
    world_side = quat_mul((math.cos(wn), w[0] * s, w[1] * s, w[2] * s), q0)
    assert not _close(b.q_wxyz, world_side, 1e-3)


def test_torque_free_symmetric_top_rates_precess_at_the_closed_form_rate():
    i1, i3, r0 = 0.01, 0.025, 8.0
    p0, q0 = 1.5, -0.7
    b = RigidBody(BodyParams(inertia_kg_m2=(i1, i1, i3)), rate_frd_rad_s=(p0, q0, r0))
    t = 1.0
    _fly(b, t, 0.0005)
    # Euler: I1 p' = (I1 - I3) q r, I1 q' = (I3 - I1) r p, r' = 0 -> (p, q) turns at omega
    om = (i3 - i1) / i1 * r0
    c, s = math.cos(om * t), math.sin(om * t)
    assert _close(b.rate_frd_rad_s, (p0 * c - q0 * s, p0 * s + q0 * c, r0), 1e-9)


def _world_momentum(b: RigidBody, inertia: tuple) -> tuple:
    """R(q) I w: the angular momentum in NED (constant when no torque acts)."""
    w, x, y, z = b.q_wxyz
    h = tuple(i * r for i, r in zip(inertia, b.rate_frd_rad_s))
    return (
        (1 - 2 * (y * y + z * z)) * h[0] + 2 * (x * y - w * z) * h[1] + 2 * (x * z + w * y) * h[2],
        2 * (x * y + w * z) * h[0] + (1 - 2 * (x * x + z * z)) * h[1] + 2 * (y * z - w * x) * h[2],
        2 * (x * z - w * y) * h[0] + 2 * (y * z + w * x) * h[1] + (1 - 2 * (x * x + y * y)) * h[2],
    )


def test_torque_free_tumble_keeps_energy_and_world_angular_momentum():
    # spin about the intermediate axis with a small perturbation: it flips over (tumbles)
    inertia = (0.01, 0.015, 0.022)
    b = RigidBody(BodyParams(inertia_kg_m2=inertia), q_wxyz=euler_to_quat(0.2, 0.1, -0.5),
                  rate_frd_rad_s=(0.05, 6.0, 0.03))
    e0 = 0.5 * sum(i * r * r for i, r in zip(inertia, b.rate_frd_rad_s))
    l0 = _world_momentum(b, inertia)
    q_start = b.rate_frd_rad_s[1]
    flipped = False
    for _ in range(6000):
        b.step(0.001, 0.0, (0.0, 0.0, 0.0))
        flipped = flipped or b.rate_frd_rad_s[1] < -0.5 * q_start
    assert flipped                                      # the motion is far from a plain spin
    e = 0.5 * sum(i * r * r for i, r in zip(inertia, b.rate_frd_rad_s))
    assert abs(e - e0) < 1e-8 * e0
    ln = math.sqrt(sum(c * c for c in l0))
    assert _close(_world_momentum(b, inertia), l0, 1e-8 * ln)


def test_quaternion_stays_unit_under_fast_tumbling_and_large_steps():
    b = RigidBody(BodyParams(inertia_kg_m2=(0.01, 0.02, 0.03)), rate_frd_rad_s=(9.0, -7.0, 12.0))
    worst = 0.0
    for _ in range(3000):
        b.step(0.01, 5.0, (0.01, -0.02, 0.005))
        worst = max(worst, abs(math.sqrt(sum(c * c for c in b.q_wxyz)) - 1.0))
    assert worst < 1e-14


def _roll_at_constant_rate_error(dt_s: float) -> float:
    """Thrust u on a body rolling at a constant rate p from level (spherical inertia), against
    the closed form of the position: the coupled translation + rotation."""
    m, u, p, t = 1.2, 15.0, 2.0, 2.0
    b = RigidBody(BodyParams(mass_kg=m, inertia_kg_m2=(0.02, 0.02, 0.02)), rate_frd_rad_s=(p, 0.0, 0.0))
    _fly(b, t, dt_s, thrust_n=u)
    k = u / (m * p)
    exact = (0.0, k * (t - math.sin(p * t) / p), 0.5 * G * t * t - k / p * (1.0 - math.cos(p * t)))
    return math.sqrt(sum((a - e) ** 2 for a, e in zip(b.pos_ned_m, exact)))


def _spin_error(dt_s: float) -> float:
    q0 = euler_to_quat(0.4, -0.3, 1.2)
    w = (3.0, -2.0, 4.0)
    b = RigidBody(BodyParams(inertia_kg_m2=(0.02, 0.02, 0.02)), q_wxyz=q0, rate_frd_rad_s=w)
    _fly(b, 2.0, dt_s)
    return math.sqrt(sum((a - e) ** 2 for a, e in zip(b.q_wxyz, _spin_exact(q0, w, 2.0))))


def _top_error(dt_s: float) -> float:
    i1, i3, r0, p0 = 0.01, 0.03, 10.0, 2.0
    b = RigidBody(BodyParams(inertia_kg_m2=(i1, i1, i3)), rate_frd_rad_s=(p0, 0.0, r0))
    _fly(b, 1.0, dt_s)
    om = (i3 - i1) / i1 * r0
    return math.hypot(b.rate_frd_rad_s[0] - p0 * math.cos(om), b.rate_frd_rad_s[1] - p0 * math.sin(om))


@pytest.mark.parametrize("error_of", [_roll_at_constant_rate_error, _spin_error, _top_error])
def test_rk4_is_fourth_order(error_of):
    """Halving dt divides the global error by about 2^4 = 16 (Euler: 2, midpoint: 4)."""
    e1, e2, e3 = error_of(0.02), error_of(0.01), error_of(0.005)
    assert e3 > 1e-12                                   # far above rounding, so the ratio means something
    for coarse, fine in ((e1, e2), (e2, e3)):
        order = math.log2(coarse / fine)
        assert 3.7 < order < 4.3, order


def test_specific_force_is_what_an_accelerometer_reads():
    m = 2.0
    level = RigidBody(BodyParams(mass_kg=m))
    assert _close(level.specific_force_frd(m * G), (0.0, 0.0, -G), 1e-12)      # hover
    assert _close(level.specific_force_frd(0.0), (0.0, 0.0, 0.0), 1e-12)       # free fall
    # facing east (yaw 90 deg): a push to the north is a push to the body's left (-y, FRD)
    east = RigidBody(BodyParams(mass_kg=m), q_wxyz=euler_to_quat(0.0, 0.0, math.pi / 2))
    assert _close(east.specific_force_frd(3.0, (4.0, 0.0, 0.0)), (0.0, -4.0 / m, -3.0 / m), 1e-12)
    # any attitude: thrust alone reads along body -z, an external force as R^T f / m
    att = (0.5, -0.4, 2.0)
    tilted = RigidBody(BodyParams(mass_kg=m), q_wxyz=euler_to_quat(*att))
    assert _close(tilted.specific_force_frd(7.0), (0.0, 0.0, -7.0 / m), 1e-12)
    f = (1.0, -2.0, 3.0)
    rot = _rot_zyx(*att)
    rt_f = [sum(rot[i][j] * f[i] for i in range(3)) / m for j in range(3)]
    assert _close(tilted.specific_force_frd(7.0, f), (rt_f[0], rt_f[1], rt_f[2] - 7.0 / m), 1e-12)
