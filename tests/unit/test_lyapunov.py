"""The law of DERIVATION.md against the true dynamics, not against itself.

L is evaluated from the *state* (position, attitude, velocity, rates, u, udot) through the
bearings; its time derivative along eqs. 1-4 under the control is taken by central finite
differences and compared with the closed form -(k1/m) x^T P(Q) x using the true Q.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from offboard.control.backstepping import LawGains, centroid_error, law, lyapunov_rate
from offboard.control.features import q_matrix
from offboard.frames import euler_to_quat, quat_to_rot

pytestmark = pytest.mark.unit

G = 9.80665
TARGET = np.array([[0.5, 0.5, 0.0], [0.5, -0.5, 0.0], [-0.5, -0.5, 0.0], [-0.5, 0.5, 0.0]])
DESIRED = np.array([0.0, 0.0, -2.0])
WEIGHTS = (1.0, 1.0, 1.0, 1.0)


def _sstar():
    s = np.zeros(3)
    for P, a in zip(TARGET, WEIGHTS):
        d = P - DESIRED
        s += a * d / np.linalg.norm(d)
    return tuple(s)


SSTAR = _sstar()


def _features(R, xi):
    bearings, ranges = [], []
    for P in TARGET:
        Pb = R.T @ (P - xi)
        r = np.linalg.norm(Pb)
        bearings.append(tuple(Pb / r))
        ranges.append(r)
    return bearings, ranges


def _L_and_controls(gains, R, xi, V, Om, u, ud, cond=None):
    bearings, ranges = _features(R, xi)
    Rt = tuple(R.reshape(-1))
    d1 = centroid_error(Rt, bearings, WEIGHTS, SSTAR, cond)
    out = law(gains, Rt, tuple(Om), tuple(V), d1, u, ud)
    return out, bearings, ranges


def _state_derivative(gains, R, xi, V, Om, u, ud, w3=0.3):
    out, _, _ = _L_and_controls(gains, R, xi, V, Om, u, ud)
    m = gains.mass_kg
    e3 = np.array([0.0, 0.0, 1.0])
    F = -u * e3 + m * G * R.T @ e3
    Omx = np.array([[0, -Om[2], Om[1]], [Om[2], 0, -Om[0]], [-Om[1], Om[0], 0]])
    return (R @ Omx, R @ V, -np.cross(Om, V) + F / m, np.array([out.w1, out.w2, w3]), ud, out.v)


angles = st.floats(-0.6, 0.6)
small = st.floats(-1.0, 1.0)
# a state near the goal (attitude, position, velocity, rates, thrust per kg, its rate) and a mass
STATE = dict(roll=angles, pitch=angles, yaw=st.floats(-math.pi, math.pi),
             n=st.floats(-2, 2), e=st.floats(-2, 2), d=st.floats(-3.5, -1.2),
             vx=small, vy=small, vz=small, p=small, q=small, r=small,
             u=st.floats(6.0, 14.0), ud=st.floats(-3.0, 3.0), m=st.floats(0.5, 3.0))
GAINS = st.sampled_from([(1.0, 2.5, 12.0, 16.0), (2.0, 4.0, 30.0, 30.0), (1.5, 6.0, 40.0, 50.0)])


@settings(max_examples=60, deadline=None)
@given(**STATE, k=GAINS)
def test_dL_dt_closed_form_matches_finite_difference(roll, pitch, yaw, n, e, d, vx, vy, vz,
                                                      p, q, r, u, ud, k, m):
    gains = LawGains(m, *k)
    R = np.array(quat_to_rot(euler_to_quat(roll, pitch, yaw))).reshape(3, 3)
    xi = np.array([n, e, d])
    V = np.array([vx, vy, vz])
    Om = np.array([p, q, r])
    u = u * m / 1.0
    dR, dxi, dV, dOm, du, dud = _state_derivative(gains, R, xi, V, Om, u, ud)
    h = 1e-5

    def L_at(s):
        out, _, _ = _L_and_controls(gains, R + s * dR, xi + s * dxi, V + s * dV, Om + s * dOm,
                                    u + s * du, ud + s * dud)
        return out.L

    fd = (L_at(h) - L_at(-h)) / (2 * h)
    out, bearings, ranges = _L_and_controls(gains, R, xi, V, Om, u, ud)
    Q = q_matrix(bearings, ranges, WEIGHTS)
    closed = lyapunov_rate(gains, Q, out.delta1, out.delta2, out.delta3, out.delta4)
    assert abs(fd - closed) <= 1e-6 * max(abs(closed), abs(fd), 1e-3 * out.L, 1e-9), (fd, closed)


def _errors_along(gains, R, xi, V, Om, u, ud, s, deriv):
    dR, dxi, dV, dOm, du, dud = deriv
    out, _, _ = _L_and_controls(gains, R + s * dR, xi + s * dxi, V + s * dV, Om + s * dOm, u + s * du, ud + s * dud)
    return [np.array(d) for d in (out.delta1, out.delta2, out.delta3, out.delta4)]


@settings(max_examples=60, deadline=None)
@given(**STATE, k=GAINS)
def test_each_error_follows_its_closed_loop_equation(roll, pitch, yaw, n, e, d, vx, vy, vz, p, q, r, u, ud, k, m):
    """delta1..delta4 differentiated numerically along the true dynamics under the law's own
    (w1, w2, v) obey DERIVATION.md section 4 term by term, with the true Q: this checks the
    law's derivative terms (F' + Omega x F in delta4, the u' term of h, the signs of w)."""
    gains = LawGains(m, *k)
    k1, k2, k3, k4 = k
    R = np.array(quat_to_rot(euler_to_quat(roll, pitch, yaw))).reshape(3, 3)
    xi, V, Om = np.array([n, e, d]), np.array([vx, vy, vz]), np.array([p, q, r])
    u = u * m
    deriv = _state_derivative(gains, R, xi, V, Om, u, ud)
    h = 1e-5
    fd = [(a - b) / (2 * h) for a, b in zip(_errors_along(gains, R, xi, V, Om, u, ud, h, deriv),
                                            _errors_along(gains, R, xi, V, Om, u, ud, -h, deriv))]
    out, bearings, ranges = _L_and_controls(gains, R, xi, V, Om, u, ud)
    Q = q_matrix(bearings, ranges, WEIGHTS)
    d1, d2, d3, d4 = (np.array(x) for x in (out.delta1, out.delta2, out.delta3, out.delta4))
    K = k2 * np.eye(3) - Q
    c = k1 / m
    want = [
        -np.cross(Om, d1) - c * Q @ d1 - c * Q @ d2,
        -np.cross(Om, d2) + c * Q @ d1 - c * K @ d2 + (k1 * k2 / m) * d3,
        -np.cross(Om, d3) + c * Q @ d1 - c * K @ d2 - (k3 / m) * d3 + ((k1 * k2 + k3) / m) * d4,
        c * Q @ d1 - c * K @ d2 - ((k1 * k2 + k3) / m) * d3 - (k4 / m) * d4,
    ]
    for i, (got, ref) in enumerate(zip(fd, want)):
        scale = max(1.0, float(np.abs(ref).max()))
        assert np.abs(got - ref).max() <= 1e-5 * scale, (i + 1, got, ref)


@settings(max_examples=60, deadline=None)
@given(**STATE)
def test_L_decreases_with_gains_that_meet_theorem_1(roll, pitch, yaw, n, e, d, vx, vy, vz, p, q, r, u, ud, m):
    """With k2..k4 chosen past Theorem 1's sufficient bounds for the Q of this state, L
    differentiated numerically along the true dynamics is negative (away from the goal)."""
    R = np.array(quat_to_rot(euler_to_quat(roll, pitch, yaw))).reshape(3, 3)
    xi, V, Om = np.array([n, e, d]), np.array([vx, vy, vz]), np.array([p, q, r])
    bearings, ranges = _features(R, xi)
    lam = np.linalg.eigvalsh(q_matrix(bearings, ranges, WEIGHTS))
    lo, hi = float(lam[0]), float(lam[-1])
    k1 = 1.0
    k2 = 1.5 * hi
    k3 = 1.5 * k1 * hi * (1.0 / lo + 1.0 / (k2 - lo))
    k4 = 1.5 * k1 * (hi / lo + (k2 - lo) / (k2 - hi))
    gains = LawGains(m, k1, k2, k3, k4)
    u = u * m
    dR, dxi, dV, dOm, du, dud = _state_derivative(gains, R, xi, V, Om, u, ud)
    h = 1e-6

    def L_at(s):
        return _L_and_controls(gains, R + s * dR, xi + s * dxi, V + s * dV, Om + s * dOm, u + s * du, ud + s * dud)[0].L

    assume(L_at(0.0) > 1e-6)   # away from the goal (at it, L and its rate are 0)
    assert (L_at(h) - L_at(-h)) / (2 * h) < 0.0


def test_centroid_error_of_a_square_seen_from_above_is_the_closed_form():
    """Four points at (+-a, +-a, 0) seen level from straight above at height z: the bearings'
    sum is (0, 0, 4 z / sqrt(2 a^2 + z^2)) at any yaw, so delta1 is vertical; zero at the
    desired height; the depth gain scales exactly that component."""
    a = 0.5

    def vertical(z):
        return 4.0 * z / math.sqrt(2 * a * a + z * z)
    for yaw in (0.0, 0.7, -2.5):
        R = quat_to_rot(euler_to_quat(0.0, 0.0, yaw))
        for z in (1.0, 2.0, 4.5):
            bearings, _ = _features(np.array(R).reshape(3, 3), np.array([0.0, 0.0, -z]))
            d1 = centroid_error(R, bearings, WEIGHTS, SSTAR)
            want = vertical(z) - vertical(2.0)
            assert abs(d1[0]) < 1e-12 and abs(d1[1]) < 1e-12 and abs(d1[2] - want) < 1e-12, (yaw, z, d1)
            d1c = centroid_error(R, bearings, WEIGHTS, SSTAR, (1.0, 1.0, 3.0))
            assert abs(d1c[0]) < 1e-12 and abs(d1c[1]) < 1e-12 and abs(d1c[2] - 3.0 * want) < 1e-12


@pytest.mark.parametrize("euler", [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-0.5, 0.4, -2.8)])
def test_conditioned_centroid_error_is_R_T_A_R_times_the_plain_one(euler):
    """The depth conditioning is the constant NED gain A = diag(cond): delta1_c = R^T A R delta1,
    here as numpy matrices from an off-centre, tilted pose (every component non-zero)."""
    R = np.array(quat_to_rot(euler_to_quat(*euler))).reshape(3, 3)
    bearings, _ = _features(R, np.array([0.7, -0.4, -2.6]))
    Rt = tuple(R.reshape(-1))
    cond = (0.5, 2.0, 3.0)
    plain = np.array(centroid_error(Rt, bearings, WEIGHTS, SSTAR))
    want = R.T @ np.diag(cond) @ R @ plain
    assert np.abs(plain).min() > 1e-3
    assert np.allclose(centroid_error(Rt, bearings, WEIGHTS, SSTAR, cond), want, rtol=0, atol=1e-13)


def test_at_the_goal_in_hover_every_error_and_the_control_are_zero():
    gains = LawGains(1.5, 1.2, 2.0, 3.0, 4.0)
    R = np.eye(3)
    out, _, _ = _L_and_controls(gains, R, DESIRED, np.zeros(3), np.zeros(3), gains.mass_kg * G, 0.0)
    flat = [out.w1, out.w2, out.v, out.L, *out.delta1, *out.delta2, *out.delta3, *out.delta4]
    assert max(abs(x) for x in flat) < 1e-12, out
