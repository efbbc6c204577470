"""The backstepping law of offboard/control/DERIVATION.md sections 3-4 (Hamel & Mahony, eqs.
15-40 corrected), pure and in plain floats.

Everything here is in the body frame (FRD) unless named _ned. Inputs are the attitude R (body
-> NED), body rates Omega, body velocity V = R^T v_ned, the measured bearings p_i, and the
controller's dynamic-extension states u (thrust, N) and udot (N/s). Outputs are the angular
accelerations w1, w2 (rad/s^2) and v = d^2u/dt^2 (N/s^2), plus the errors delta1..delta4 and
the storage function L for status and tests.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from offboard.types import Mat3, Vec3


@dataclass(frozen=True, slots=True)
class LawGains:
    """Gains k1..k4 (> 0), mass (kg) and gravity (m/s^2). The law derives c3 = m/(k1^2 k2) and
    c4 = m^2/(k1^2 k2 (k1 k2 + k3)) from them on each call."""

    mass_kg: float
    k1: float
    k2: float
    k3: float
    k4: float
    gravity_m_s2: float = 9.80665


class LawOutput(NamedTuple):
    """One evaluation of the law: angular accelerations w1, w2 (rad/s^2), v = d^2u/dt^2
    (N/s^2), the errors delta1..delta4 (body FRD) and the storage function L. A tuple, so the
    controller's every-tick call builds it at the cost of a tuple."""

    w1: float
    w2: float
    v: float
    delta1: Vec3
    delta2: Vec3
    delta3: Vec3
    delta4: Vec3
    L: float


def centroid_error(R: Mat3, bearings_frd: Sequence[Vec3], weights: Sequence[float],
                   sstar_ned: Vec3, cond_ned: Vec3 | None = None) -> Vec3:
    """delta1 = sum alpha_i (p_i - R^T pbar*_i), with sstar_ned = sum alpha_i pbar*_i.

    cond_ned = (a_n, a_e, a_d) applies a constant inertial-frame gain A = diag(cond_ned):
    delta1 = R^T A R delta1_plain (depth conditioning; offboard/control/DERIVATION.md section 7).
    """
    sx = sy = sz = 0.0
    for (px, py, pz), a in zip(bearings_frd, weights):
        sx += a * px
        sy += a * py
        sz += a * pz
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
    n0, n1, n2 = sstar_ned
    if cond_ned is None:
        return (sx - (r0 * n0 + r3 * n1 + r6 * n2),
                sy - (r1 * n0 + r4 * n1 + r7 * n2),
                sz - (r2 * n0 + r5 * n1 + r8 * n2))
    # rotate into NED, scale, rotate back: avoids R^T A R as a matrix
    en = (r0 * sx + r1 * sy + r2 * sz - n0) * cond_ned[0]
    ee = (r3 * sx + r4 * sy + r5 * sz - n1) * cond_ned[1]
    ed = (r6 * sx + r7 * sy + r8 * sz - n2) * cond_ned[2]
    return (r0 * en + r3 * ee + r6 * ed, r1 * en + r4 * ee + r7 * ed, r2 * en + r5 * ee + r8 * ed)


def law(gains: LawGains, R: Mat3, rate_frd: Vec3, vel_frd: Vec3, delta1: Vec3,
        u_n: float, udot_n_s: float) -> LawOutput:
    """One evaluation of the law. u_n must be > 0 (the thrust cannot be inverted at zero);
    the caller keeps it inside the thrust envelope."""
    m = gains.mass_kg
    k1, k2, k3, k4 = gains.k1, gains.k2, gains.k3, gains.k4
    g = gains.gravity_m_s2
    c3 = m / (k1 * k1 * k2)
    c4 = m * m / (k1 * k1 * k2 * (k1 * k2 + k3))
    wx, wy, wz = rate_frd
    d1x, d1y, d1z = delta1
    mk = m / k1
    d2x, d2y, d2z = mk * vel_frd[0] - d1x, mk * vel_frd[1] - d1y, mk * vel_frd[2] - d1z
    # F = -u e3 + m g R^T e3 ; R^T e3 is the third row of R
    mg = m * g
    fx = mg * R[6]
    fy = mg * R[7]
    fz = mg * R[8] - u_n
    d3x, d3y, d3z = c3 * fx + d2x, c3 * fy + d2y, c3 * fz + d2z
    # Fdot + Omega x F = -udot e3 - u (Omega x e3),  Omega x e3 = (wy, -wx, 0)
    d4x = -c4 * u_n * wy + d3x
    d4y = c4 * u_n * wx + d3y
    d4z = -c4 * udot_n_s + d3z
    a = k1 * k2 / m
    b = (k1 * k2 + k3 + k4) / m
    # G_des = (Omega x d3 - a d3 - b d4) / c4 ;  h = G_des + udot (Omega x e3)
    gx = (wy * d3z - wz * d3y - a * d3x - b * d4x) / c4
    gy = (wz * d3x - wx * d3z - a * d3y - b * d4y) / c4
    gz = (wx * d3y - wy * d3x - a * d3z - b * d4z) / c4
    hx = gx + udot_n_s * wy
    hy = gy - udot_n_s * wx
    hz = gz
    L = 0.5 * (d1x * d1x + d1y * d1y + d1z * d1z + d2x * d2x + d2y * d2y + d2z * d2z
               + d3x * d3x + d3y * d3y + d3z * d3z + d4x * d4x + d4y * d4y + d4z * d4z)
    return LawOutput(hy / u_n, -hx / u_n, -hz, delta1, (d2x, d2y, d2z), (d3x, d3y, d3z), (d4x, d4y, d4z), L)


def lyapunov_rate(gains: LawGains, Q, d1: Vec3, d2: Vec3, d3: Vec3, d4: Vec3) -> float:
    """dL/dt in closed form (offboard/control/DERIVATION.md section 5), for a known Q (numpy 3x3). For tests and checks."""
    import numpy as np

    k1, k2, k3, k4, m = gains.k1, gains.k2, gains.k3, gains.k4, gains.mass_kg
    D1, D2, D3, D4 = (np.asarray(x, dtype=float) for x in (d1, d2, d3, d4))
    K = k2 * np.eye(3) - Q
    val = (-D1 @ Q @ D1 - D2 @ K @ D2 + D3 @ Q @ D1 + D3 @ Q @ D2 - (k3 / k1) * D3 @ D3
           + D4 @ Q @ D1 - D4 @ K @ D2 - (k4 / k1) * D4 @ D4)
    return float(k1 / m * val)

