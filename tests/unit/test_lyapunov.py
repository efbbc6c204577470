"""The law of DERIVATION.md against the true dynamics, not against itself.

L is evaluated from the *state* (position, attitude, velocity, rates, u, udot) through the
bearings; its time derivative along eqs. 1-4 under the control is taken by central finite
differences and compared with the closed form -(k1/m) x^T P(Q) x using the true Q.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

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


@settings(max_examples=60, deadline=None)
@given(roll=angles, pitch=angles, yaw=st.floats(-math.pi, math.pi),
       n=st.floats(-2, 2), e=st.floats(-2, 2), d=st.floats(-3.5, -1.2),
       vx=small, vy=small, vz=small, p=small, q=small, r=small,
       u=st.floats(6.0, 14.0), ud=st.floats(-3.0, 3.0),
       k=st.sampled_from([(1.0, 2.5, 12.0, 16.0), (2.0, 4.0, 30.0, 30.0), (1.5, 6.0, 40.0, 50.0)]),
       m=st.floats(0.5, 3.0))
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
