"""Integral action the Lyapunov way: a constant inertial force disturbance estimated by the law.

The vehicle obeys m v' = F + d, with d a constant force in NED (N): steady wind on the drag,
a thrust-model error, a mount that tilts the thrust. The law uses F_m = F_hat + R^T d_hat for
its force, the update

    d_hat' = (gamma / k1) R (delta2 + delta3 + delta4)        (NED, N/s)

cancels the unknown term of L' in L_a = L + |d - d_hat|^2 / (2 gamma), and the estimate is
projected onto the ball |d_hat| <= max_n (offboard/control/ESTIMATOR.md section 3 derives it).

How the law takes F_m without a second copy of it: only delta3 and delta4 (through delta3) see
the force, and the law's commands depend on delta3, delta4 alone; passing
delta1 - c3 R^T d_hat in place of delta1 raises delta2 and hence delta3 by c3 R^T d_hat, which
is F_m's delta3. `shifted_delta1` does that; `finish` takes the true delta2 back, recomputes L,
adds the d_hat' feed-forward the derivation needs in delta4' and steps the estimate.

Pure: plain floats, no clock; dt comes from the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.types import Mat3, Vec3


@dataclass(frozen=True, slots=True)
class DisturbanceParams:
    """enabled: estimate d; rate: gamma (N^2/s, the update's gain); max_n: radius of the ball
    the estimate is projected onto (N, NED)."""

    enabled: bool = False
    rate: float = 0.12
    max_n: float = 3.0


class DisturbanceEstimator:
    """d_hat (N, NED) and the law's use of it. One per controller; reset() at engagement."""

    __slots__ = ("p", "c3", "c4", "k1", "d_hat_ned_n", "_shift_frd")

    def __init__(self, params: DisturbanceParams, mass_kg: float, k1: float, k2: float, k3: float):
        self.p = params
        self.k1 = k1
        self.c3 = mass_kg / (k1 * k1 * k2)
        self.c4 = mass_kg * mass_kg / (k1 * k1 * k2 * (k1 * k2 + k3))
        self.d_hat_ned_n: Vec3 = (0.0, 0.0, 0.0)
        self._shift_frd: Vec3 = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        self.d_hat_ned_n = (0.0, 0.0, 0.0)
        self._shift_frd = (0.0, 0.0, 0.0)

    def shifted_delta1(self, R: Mat3, delta1: Vec3) -> Vec3:
        """delta1 - c3 R^T d_hat: what the law takes so that its delta3 is c3 F_m + delta2."""
        n, e, d = self.d_hat_ned_n
        c3 = self.c3
        sx = c3 * (R[0] * n + R[3] * e + R[6] * d)
        sy = c3 * (R[1] * n + R[4] * e + R[7] * d)
        sz = c3 * (R[2] * n + R[5] * e + R[8] * d)
        self._shift_frd = (sx, sy, sz)
        return (delta1[0] - sx, delta1[1] - sy, delta1[2] - sz)

    def finish(self, R: Mat3, dt_s: float, u_n: float, w1: float, w2: float, v: float,
               d1s: Vec3, d2s: Vec3, d3: Vec3, d4: Vec3, adapt: bool = True) -> tuple[float, float, float, Vec3, Vec3, float]:
        """From the law's outputs on the shifted delta1 (d1s, d2s) to the true ones: returns
        (w1, w2, v, delta1, delta2, L) and steps d_hat over dt_s.

        delta4' = c4 Phi' + delta3' and delta3' holds c3 R^T d_hat' (the law's force moves with
        d_hat): Phi'_des gets -(c3/c4) R^T d_hat', i.e. h += that, w1 = h2/u, w2 = -h1/u, v = -h3."""
        sx, sy, sz = self._shift_frd
        d1 = (d1s[0] + sx, d1s[1] + sy, d1s[2] + sz)
        d2 = (d2s[0] - sx, d2s[1] - sy, d2s[2] - sz)
        L = 0.5 * (d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2] + d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
                   + d3[0] * d3[0] + d3[1] * d3[1] + d3[2] * d3[2] + d4[0] * d4[0] + d4[1] * d4[1] + d4[2] * d4[2])
        # the update law in the body frame: tau_frd = (gamma / k1) (d2 + d3 + d4)
        gk = self.p.rate / self.k1 if adapt else 0.0
        tx, ty, tz = gk * (d2[0] + d3[0] + d4[0]), gk * (d2[1] + d3[1] + d4[1]), gk * (d2[2] + d3[2] + d4[2])
        # to NED
        tn = R[0] * tx + R[1] * ty + R[2] * tz
        te = R[3] * tx + R[4] * ty + R[5] * tz
        td = R[6] * tx + R[7] * ty + R[8] * tz
        tn, te, td = self._project(tn, te, td)
        if not (math.isfinite(tn) and math.isfinite(te) and math.isfinite(td)):
            return w1, w2, v, d1, d2, L
        # the feed-forward of d_hat' (body frame)
        k = self.c3 / self.c4
        bx = -k * (R[0] * tn + R[3] * te + R[6] * td)
        by = -k * (R[1] * tn + R[4] * te + R[7] * td)
        bz = -k * (R[2] * tn + R[5] * te + R[8] * td)
        w1 += by / u_n
        w2 -= bx / u_n
        v -= bz
        if dt_s > 0.0:
            n, e, d = self.d_hat_ned_n
            self.d_hat_ned_n = self._clip(n + tn * dt_s, e + te * dt_s, d + td * dt_s)
        return w1, w2, v, d1, d2, L

    def _project(self, tn: float, te: float, td: float) -> tuple[float, float, float]:
        """Projection onto the ball: on its boundary, the outward part of the update is removed
        (d~ . (Proj tau - tau) <= 0 for any true |d| <= max_n, so L_a' only gets smaller)."""
        n, e, d = self.d_hat_ned_n
        r2 = n * n + e * e + d * d
        rmax = self.p.max_n
        if r2 >= rmax * rmax and r2 > 0.0:
            out = n * tn + e * te + d * td
            if out > 0.0:
                k = out / r2
                return tn - k * n, te - k * e, td - k * d
        return tn, te, td

    def _clip(self, n: float, e: float, d: float) -> Vec3:
        r = math.sqrt(n * n + e * e + d * d)
        rmax = self.p.max_n
        if r > rmax:
            k = rmax / r
            return (n * k, e * k, d * k)
        return (n, e, d)
