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
    def step(self, dt_s: float, thrust_n: float, torque_frd_nm: Vec3,
             force_ext_ned_n: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """Advance dt_s with inputs held constant (RK4), then renormalise the quaternion.

        The derivative (eqs. 1-4; thrust along body -z: NED accel = -u/m R e3 + g e3 + f_ext/m;
        quaternion rate 0.5 q * (0, w); Euler's equations for the rates) is written out for each
        of the four stages in plain locals: the same operations in the same order as the
        textbook RK4 over the 13-vector (x + h k elementwise, x + dt/6 (k1 + 2 (k2 + k3) + k4)),
        so bit-identical to it, at ~0.6x its cost with lists (it runs at 1 kHz). The vehicle's
        hot path sitl/vehicle_steps.py has a copy inline: change both."""
        tx, ty, tz = torque_frd_nm
        m = self._m
        fn, fe, fd = force_ext_ned_n[0] / m, force_ext_ned_n[1] / m, force_ext_ned_n[2] / m
        um = thrust_n / m
        # hoisted: -um * 2.0 * (..) parses as ((-um) * 2.0) * (..), the same rounding
        num = -um
        num2 = num * 2.0
        ix, iy, iz, g = self._ix, self._iy, self._iz, self._g
        h = 0.5 * dt_s
        pn, pe, pd, vn, ve, vd, w, qx, qy, qz, p, q, r = self.x
        # k1 at x
        an1 = num2 * (qx * qz + w * qy) + fn
        ae1 = num2 * (qy * qz - w * qx) + fe
        ad1 = num * (1.0 - 2.0 * (qx * qx + qy * qy)) + g + fd
        dw1 = 0.5 * (-qx * p - qy * q - qz * r)
        dx1 = 0.5 * (w * p + qy * r - qz * q)
        dy1 = 0.5 * (w * q + qz * p - qx * r)
        dz1 = 0.5 * (w * r + qx * q - qy * p)
        dp1 = (tx - (q * iz * r - r * iy * q)) / ix
        dq1 = (ty - (r * ix * p - p * iz * r)) / iy
        dr1 = (tz - (p * iy * q - q * ix * p)) / iz
        # k2 at x + h k1
        w2 = w + h * dw1
        x2 = qx + h * dx1
        y2 = qy + h * dy1
        z2 = qz + h * dz1
        p2, q2, r2 = p + h * dp1, q + h * dq1, r + h * dr1
        vn2, ve2, vd2 = vn + h * an1, ve + h * ae1, vd + h * ad1
        an2 = num2 * (x2 * z2 + w2 * y2) + fn
        ae2 = num2 * (y2 * z2 - w2 * x2) + fe
        ad2 = num * (1.0 - 2.0 * (x2 * x2 + y2 * y2)) + g + fd
        dw2 = 0.5 * (-x2 * p2 - y2 * q2 - z2 * r2)
        dx2 = 0.5 * (w2 * p2 + y2 * r2 - z2 * q2)
        dy2 = 0.5 * (w2 * q2 + z2 * p2 - x2 * r2)
        dz2 = 0.5 * (w2 * r2 + x2 * q2 - y2 * p2)
        dp2 = (tx - (q2 * iz * r2 - r2 * iy * q2)) / ix
        dq2 = (ty - (r2 * ix * p2 - p2 * iz * r2)) / iy
        dr2 = (tz - (p2 * iy * q2 - q2 * ix * p2)) / iz
        # k3 at x + h k2
        w3 = w + h * dw2
        x3 = qx + h * dx2
        y3 = qy + h * dy2
        z3 = qz + h * dz2
        p3, q3, r3 = p + h * dp2, q + h * dq2, r + h * dr2
        vn3, ve3, vd3 = vn + h * an2, ve + h * ae2, vd + h * ad2
        an3 = num2 * (x3 * z3 + w3 * y3) + fn
        ae3 = num2 * (y3 * z3 - w3 * x3) + fe
        ad3 = num * (1.0 - 2.0 * (x3 * x3 + y3 * y3)) + g + fd
        dw3 = 0.5 * (-x3 * p3 - y3 * q3 - z3 * r3)
        dx3 = 0.5 * (w3 * p3 + y3 * r3 - z3 * q3)
        dy3 = 0.5 * (w3 * q3 + z3 * p3 - x3 * r3)
        dz3 = 0.5 * (w3 * r3 + x3 * q3 - y3 * p3)
        dp3 = (tx - (q3 * iz * r3 - r3 * iy * q3)) / ix
        dq3 = (ty - (r3 * ix * p3 - p3 * iz * r3)) / iy
        dr3 = (tz - (p3 * iy * q3 - q3 * ix * p3)) / iz
        # k4 at x + dt k3
        w4 = w + dt_s * dw3
        x4 = qx + dt_s * dx3
        y4 = qy + dt_s * dy3
        z4 = qz + dt_s * dz3
        p4, q4, r4 = p + dt_s * dp3, q + dt_s * dq3, r + dt_s * dr3
        vn4, ve4, vd4 = vn + dt_s * an3, ve + dt_s * ae3, vd + dt_s * ad3
        an4 = num2 * (x4 * z4 + w4 * y4) + fn
        ae4 = num2 * (y4 * z4 - w4 * x4) + fe
        ad4 = num * (1.0 - 2.0 * (x4 * x4 + y4 * y4)) + g + fd
        dw4 = 0.5 * (-x4 * p4 - y4 * q4 - z4 * r4)
        dx4 = 0.5 * (w4 * p4 + y4 * r4 - z4 * q4)
        dy4 = 0.5 * (w4 * q4 + z4 * p4 - x4 * r4)
        dz4 = 0.5 * (w4 * r4 + x4 * q4 - y4 * p4)
        dp4 = (tx - (q4 * iz * r4 - r4 * iy * q4)) / ix
        dq4 = (ty - (r4 * ix * p4 - p4 * iz * r4)) / iy
        dr4 = (tz - (p4 * iy * q4 - q4 * ix * p4)) / iz
        s6 = dt_s / 6.0
        nw = w + s6 * (dw1 + 2.0 * (dw2 + dw3) + dw4)
        nqx = qx + s6 * (dx1 + 2.0 * (dx2 + dx3) + dx4)
        nqy = qy + s6 * (dy1 + 2.0 * (dy2 + dy3) + dy4)
        nqz = qz + s6 * (dz1 + 2.0 * (dz2 + dz3) + dz4)
        n = math.sqrt(nw * nw + nqx * nqx + nqy * nqy + nqz * nqz)
        self.x = [
            pn + s6 * (vn + 2.0 * (vn2 + vn3) + vn4),
            pe + s6 * (ve + 2.0 * (ve2 + ve3) + ve4),
            pd + s6 * (vd + 2.0 * (vd2 + vd3) + vd4),
            vn + s6 * (an1 + 2.0 * (an2 + an3) + an4),
            ve + s6 * (ae1 + 2.0 * (ae2 + ae3) + ae4),
            vd + s6 * (ad1 + 2.0 * (ad2 + ad3) + ad4),
            nw / n, nqx / n, nqy / n, nqz / n,
            p + s6 * (dp1 + 2.0 * (dp2 + dp3) + dp4),
            q + s6 * (dq1 + 2.0 * (dq2 + dq3) + dq4),
            r + s6 * (dr1 + 2.0 * (dr2 + dr3) + dr4),
        ]
        self.t_s += dt_s
