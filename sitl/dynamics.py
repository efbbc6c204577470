"""Rigid-body dynamics of eqs. 1-4 of Hamel & Mahony, integrated with RK4 in plain floats.

State in NED/FRD: position (m), velocity (m/s, NED), attitude quaternion (w, x, y, z; body ->
NED), body rates (rad/s, FRD). Inputs held constant over a step: thrust along body -z (N),
body torque (N m, FRD), and an external force in NED (N; wind, ground contact).
The paper writes velocity in the body frame (V); integrating NED velocity is the same motion
and keeps gravity constant, and V = R^T v_ned is recovered exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.types import Quat, Vec3

G_M_S2 = 9.80665  # PX4's CONSTANTS_ONE_G; ArduPilot's GRAVITY_MSS is the same


@dataclass(frozen=True, slots=True)
class BodyParams:
    """Mass (kg) and principal inertia (kg m^2) of the airframe."""

    mass_kg: float = 1.0
    inertia_kg_m2: Vec3 = (0.01, 0.01, 0.02)
    gravity_m_s2: float = G_M_S2


class RigidBody:
    """Eqs. 1-4 with F = -u e3 + m g R^T e3 (plus an optional external NED force).

    The state is one flat list of floats, `x`, because `step` runs at 1 kHz in the lockstep
    simulator; read it through the properties.
    """

    __slots__ = ("params", "x", "t_s", "_m", "_ix", "_iy", "_iz", "_g")

    def __init__(self, params: BodyParams = BodyParams(),
                 pos_ned_m: Vec3 = (0.0, 0.0, 0.0), vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0),
                 q_wxyz: Quat = (1.0, 0.0, 0.0, 0.0), rate_frd_rad_s: Vec3 = (0.0, 0.0, 0.0)):
        self.params = params
        self._m = params.mass_kg
        self._ix, self._iy, self._iz = params.inertia_kg_m2
        self._g = params.gravity_m_s2
        # x = [pn, pe, pd, vn, ve, vd, qw, qx, qy, qz, p, q, r]
        self.x = [*pos_ned_m, *vel_ned_m_s, *q_wxyz, *rate_frd_rad_s]
        self.t_s = 0.0

    # --- views -------------------------------------------------------------------------
    @property
    def pos_ned_m(self) -> Vec3:
        return (self.x[0], self.x[1], self.x[2])

    @property
    def vel_ned_m_s(self) -> Vec3:
        return (self.x[3], self.x[4], self.x[5])

    @property
    def q_wxyz(self) -> Quat:
        return (self.x[6], self.x[7], self.x[8], self.x[9])

    @property
    def rate_frd_rad_s(self) -> Vec3:
        return (self.x[10], self.x[11], self.x[12])

    def set_state(self, pos_ned_m: Vec3 | None = None, vel_ned_m_s: Vec3 | None = None,
                  q_wxyz: Quat | None = None, rate_frd_rad_s: Vec3 | None = None) -> None:
        if pos_ned_m is not None:
            self.x[0:3] = pos_ned_m
        if vel_ned_m_s is not None:
            self.x[3:6] = vel_ned_m_s
        if q_wxyz is not None:
            self.x[6:10] = q_wxyz
        if rate_frd_rad_s is not None:
            self.x[10:13] = rate_frd_rad_s

    def specific_force_frd(self, thrust_n: float, force_ext_ned: Vec3 = (0.0, 0.0, 0.0)) -> Vec3:
        """What an accelerometer reads (m/s^2, FRD): non-gravitational force / mass."""
        w, qx, qy, qz = self.x[6], self.x[7], self.x[8], self.x[9]
        m = self._m
        fx, fy, fz = force_ext_ned[0] / m, force_ext_ned[1] / m, force_ext_ned[2] / m
        # R^T f_ext
        bx = (1 - 2 * (qy * qy + qz * qz)) * fx + 2 * (qx * qy + w * qz) * fy + 2 * (qx * qz - w * qy) * fz
        by = 2 * (qx * qy - w * qz) * fx + (1 - 2 * (qx * qx + qz * qz)) * fy + 2 * (qy * qz + w * qx) * fz
        bz = 2 * (qx * qz + w * qy) * fx + 2 * (qy * qz - w * qx) * fy + (1 - 2 * (qx * qx + qy * qy)) * fz
        return (bx, by, bz - thrust_n / m)

    # --- integration -------------------------------------------------------------------
    def step(self, dt_s: float, thrust_n: float, torque_frd_nm: Vec3,
             force_ext_ned_n: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """Advance dt_s with inputs held constant (classic RK4), then renormalise the quaternion.

        The derivative (eqs. 1-4; thrust along body -z: NED accel = -u/m R e3 + g e3 + f_ext/m;
        quaternion rate 0.5 q * (0, w); Euler's equations for the rates) is evaluated once per
        stage in the loop, on plain locals rather than lists. The stage points are x + c k and
        the update x + dt/6 (k1 + 2 (k2 + k3) + k4), elementwise over the 13-vector with the
        operations in that order. The position does not enter the derivative, so a stage
        carries only velocity, attitude and rates."""
        tx, ty, tz = torque_frd_nm
        m = self._m
        fn, fe, fd = force_ext_ned_n[0] / m, force_ext_ned_n[1] / m, force_ext_ned_n[2] / m
        # -u/m R e3 with R e3 = (2 (x z + w y), 2 (y z - w x), 1 - 2 (x^2 + y^2)); the negation
        # is exact, so hoisting it out of the stages changes no bit
        num = -(thrust_n / m)
        num2 = num * 2.0
        ix, iy, iz, g = self._ix, self._iy, self._iz, self._g
        pn, pe, pd, vn, ve, vd, w, qx, qy, qz, p, q, r = self.x
        # the stage point, starting at x
        sn, se, sd, sw, sx, sy, sz, sp, sq, sr = vn, ve, vd, w, qx, qy, qz, p, q, r
        h = 0.5 * dt_s
        ks = []
        for c in (h, h, dt_s, 0.0):
            an = num2 * (sx * sz + sw * sy) + fn
            ae = num2 * (sy * sz - sw * sx) + fe
            ad = num * (1.0 - 2.0 * (sx * sx + sy * sy)) + g + fd
            dw = 0.5 * (-sx * sp - sy * sq - sz * sr)
            dx = 0.5 * (sw * sp + sy * sr - sz * sq)
            dy = 0.5 * (sw * sq + sz * sp - sx * sr)
            dz = 0.5 * (sw * sr + sx * sq - sy * sp)
            dp = (tx - (sq * iz * sr - sr * iy * sq)) / ix
            dq = (ty - (sr * ix * sp - sp * iz * sr)) / iy
            dr = (tz - (sp * iy * sq - sq * ix * sp)) / iz
            ks.append((sn, se, sd, an, ae, ad, dw, dx, dy, dz, dp, dq, dr))
            if not c:      # k4 taken: no fifth stage point
                break
            sn, se, sd = vn + c * an, ve + c * ae, vd + c * ad
            sw, sx, sy, sz = w + c * dw, qx + c * dx, qy + c * dy, qz + c * dz
            sp, sq, sr = p + c * dp, q + c * dq, r + c * dr
        s6 = dt_s / 6.0
        x = [a + s6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(self.x, *ks)]
        nw, nqx, nqy, nqz = x[6:10]
        n = math.sqrt(nw * nw + nqx * nqx + nqy * nqy + nqz * nqz)
        x[6:10] = nw / n, nqx / n, nqy / n, nqz / n
        self.x = x
        self.t_s += dt_s
