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

    Attributes are plain floats so a step costs ~10 us; read them through the properties.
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
    def _rates_of(self, w: float, qx: float, qy: float, qz: float, p: float, q: float, r: float,
                  um: float, tx: float, ty: float, tz: float, fn: float, fe: float,
                  fd: float) -> tuple[float, ...]:
        """d/dt of (velocity NED, quaternion, body rates) at one state: eqs. 1-4, thrust acts
        along body -z: NED accel = -u/m * R e3 + g e3 + f_ext/m."""
        ix, iy, iz = self._ix, self._iy, self._iz
        return (
            -um * 2.0 * (qx * qz + w * qy) + fn,
            -um * 2.0 * (qy * qz - w * qx) + fe,
            -um * (1.0 - 2.0 * (qx * qx + qy * qy)) + self._g + fd,
            0.5 * (-qx * p - qy * q - qz * r),
            0.5 * (w * p + qy * r - qz * q),
            0.5 * (w * q + qz * p - qx * r),
            0.5 * (w * r + qx * q - qy * p),
            (tx - (q * iz * r - r * iy * q)) / ix,
            (ty - (r * ix * p - p * iz * r)) / iy,
            (tz - (p * iy * q - q * ix * p)) / iz,
        )

    def step(self, dt_s: float, thrust_n: float, torque_frd_nm: Vec3,
             force_ext_ned_n: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """Advance dt_s with inputs held constant (RK4), then renormalise the quaternion.

        Unrolled over the state (no per-stage lists): the same operations in the same order as
        the textbook RK4 over the 13-vector (x + h k elementwise, x + dt/6 (k1 + 2 (k2 + k3) + k4)),
        so bit-identical to it, at about half the cost (it runs at 1 kHz)."""
        tx, ty, tz = torque_frd_nm
        m = self._m
        fn, fe, fd = force_ext_ned_n[0] / m, force_ext_ned_n[1] / m, force_ext_ned_n[2] / m
        um = thrust_n / m
        f = self._rates_of
        h = 0.5 * dt_s
        pn, pe, pd, vn, ve, vd, w, qx, qy, qz, p, q, r = self.x
        # k1 at x; k2 at x + h k1; k3 at x + h k2; k4 at x + dt k3 (position rates: the velocities)
        a1 = f(w, qx, qy, qz, p, q, r, um, tx, ty, tz, fn, fe, fd)
        vn2, ve2, vd2 = vn + h * a1[0], ve + h * a1[1], vd + h * a1[2]
        a2 = f(w + h * a1[3], qx + h * a1[4], qy + h * a1[5], qz + h * a1[6],
               p + h * a1[7], q + h * a1[8], r + h * a1[9], um, tx, ty, tz, fn, fe, fd)
        vn3, ve3, vd3 = vn + h * a2[0], ve + h * a2[1], vd + h * a2[2]
        a3 = f(w + h * a2[3], qx + h * a2[4], qy + h * a2[5], qz + h * a2[6],
               p + h * a2[7], q + h * a2[8], r + h * a2[9], um, tx, ty, tz, fn, fe, fd)
        vn4, ve4, vd4 = vn + dt_s * a3[0], ve + dt_s * a3[1], vd + dt_s * a3[2]
        a4 = f(w + dt_s * a3[3], qx + dt_s * a3[4], qy + dt_s * a3[5], qz + dt_s * a3[6],
               p + dt_s * a3[7], q + dt_s * a3[8], r + dt_s * a3[9], um, tx, ty, tz, fn, fe, fd)
        s6 = dt_s / 6.0
        nw = w + s6 * (a1[3] + 2.0 * (a2[3] + a3[3]) + a4[3])
        nqx = qx + s6 * (a1[4] + 2.0 * (a2[4] + a3[4]) + a4[4])
        nqy = qy + s6 * (a1[5] + 2.0 * (a2[5] + a3[5]) + a4[5])
        nqz = qz + s6 * (a1[6] + 2.0 * (a2[6] + a3[6]) + a4[6])
        n = math.sqrt(nw * nw + nqx * nqx + nqy * nqy + nqz * nqz)
        self.x = [
            pn + s6 * (vn + 2.0 * (vn2 + vn3) + vn4),
            pe + s6 * (ve + 2.0 * (ve2 + ve3) + ve4),
            pd + s6 * (vd + 2.0 * (vd2 + vd3) + vd4),
            vn + s6 * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0]),
            ve + s6 * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1]),
            vd + s6 * (a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2]),
            nw / n, nqx / n, nqy / n, nqz / n,
            p + s6 * (a1[7] + 2.0 * (a2[7] + a3[7]) + a4[7]),
            q + s6 * (a1[8] + 2.0 * (a2[8] + a3[8]) + a4[8]),
            r + s6 * (a1[9] + 2.0 * (a2[9] + a3[9]) + a4[9]),
        ]
        self.t_s += dt_s
