"""The autopilots' own position cascade (both flavours): position P -> velocity PI ->
acceleration -> tilt + collective, written into the vehicle's inner loop as an attitude setpoint.

Frames: NED world, FRD body; m, m/s, m/s^2, rad. Runs at the autopilot tick (100 Hz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from offboard.frames import quat_to_euler, rot_to_quat
from offboard.types import Quat
from sitl.vehicle import Vehicle


def yaw_of(q: Quat) -> float:
    """Heading (rad, ZYX yaw) of an attitude body FRD -> NED."""
    return quat_to_euler(q)[2]


def q_from_b3_yaw(b3: tuple[float, float, float], yaw: float) -> tuple[float, float, float, float]:
    """Attitude whose body z axis (down) is b3 (unit, NED) with heading yaw (PX4's bodyzToAttitude)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    # body x projected: c = (cos yaw, sin yaw, 0); b2 = b3 x c normalised; b1 = b2 x b3
    b2 = (b3[1] * 0.0 - b3[2] * sy, b3[2] * cy - b3[0] * 0.0, b3[0] * sy - b3[1] * cy)
    n = math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2) or 1.0
    b2 = (b2[0] / n, b2[1] / n, b2[2] / n)
    b1 = (b2[1] * b3[2] - b2[2] * b3[1], b2[2] * b3[0] - b2[0] * b3[2], b2[0] * b3[1] - b2[1] * b3[0])
    # R columns are b1, b2, b3 (row-major 9-tuple)
    return rot_to_quat((b1[0], b2[0], b3[0], b1[1], b2[1], b3[1], b1[2], b2[2], b3[2]))


@dataclass(frozen=True, slots=True)
class CascadeGains:
    """Gains and limits of an autopilot's position -> velocity cascade (SI units).

    kp_*: velocity (m/s) per m of position error; kv_*: acceleration (m/s^2) per m/s of velocity
    error; ki_*: its integral (m/s^2 per m); kd_xy: m/s^2 per m/s^2 of measured acceleration
    (derivative on the measurement, as PX4's MPC_XY_VEL_D_ACC and ArduPilot's PSC_VELXY_D act);
    tilt_max_rad: thrust-vector tilt limit; vmax_*: velocity-setpoint limits (m/s).
    """

    kp_xy: float
    kp_z: float
    kv_xy: float
    ki_xy: float
    kd_xy: float
    kv_z: float
    ki_z: float
    tilt_max_rad: float
    vmax_xy: float
    vmax_up: float
    vmax_dn: float


# PX4 mc_pos_control defaults: MPC_XY_P 0.95, MPC_Z_P 1.0, MPC_XY_VEL_P_ACC 1.8,
# MPC_XY_VEL_I_ACC 0.4, MPC_XY_VEL_D_ACC 0.2, MPC_Z_VEL_P_ACC 4, MPC_Z_VEL_I_ACC 2,
# MPC_TILTMAX_AIR 45 deg, MPC_XY_VEL_MAX 12, MPC_Z_VEL_MAX_UP 3, MPC_Z_VEL_MAX_DN 1.5
PX4_CASCADE = CascadeGains(0.95, 1.0, 1.8, 0.4, 0.2, 4.0, 2.0, math.radians(45.0), 12.0, 3.0, 1.5)
# ArduCopter AC_PosControl defaults: PSC_POSXY_P 1, PSC_VELXY_P 2, PSC_VELXY_I 1, PSC_VELXY_D 0.5,
# PSC_POSZ_P 1, PSC_VELZ_P 5 (its PSC_ACCZ_P 0.5 / I 1 throttle loop folded into the vertical
# integrator), ANGLE_MAX 30 deg, WPNAV_SPEED 10, WPNAV_SPEED_UP 2.5, WPNAV_SPEED_DN 1.5 m/s
ARDUPILOT_CASCADE = CascadeGains(1.0, 1.0, 2.0, 1.0, 0.5, 5.0, 1.0, math.radians(30.0), 10.0, 2.5, 1.5)
ACC_FILTER_HZ = 5.0     # low-pass on the measured acceleration feeding the D term (PSC_VELXY_FLTD)


def estimated_state(v: Vehicle, est_error_ned_m: tuple[float, float, float] | list[float],
                    vel_error_ned_m_s: tuple[float, float, float] | list[float] = (0.0, 0.0, 0.0)
                    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(position m, velocity m/s), NED: the autopilot's own estimate, exactly what its
    LOCAL_POSITION_NED streams (sitl/messages.py `Telemetry._est`, `local_position`): the true
    position plus the estimate error (the autopilot's `wander`), and the body's velocity plus
    its error (sitl.estimate_error; zero unless the errors are "recorded"). External setpoints are flown on it, as PX4's and
    ArduPilot's position controllers run on their EKF's output, never on the true state; the
    clients' laws read the same numbers."""
    x = v.body.x
    return ((x[0] + est_error_ned_m[0], x[1] + est_error_ned_m[1], x[2] + est_error_ned_m[2]),
            (x[3] + vel_error_ned_m_s[0], x[4] + vel_error_ned_m_s[1], x[5] + vel_error_ned_m_s[2]))


class PositionController:
    """The autopilot's own cascade: position P -> velocity PI -> acceleration -> tilt + collective.

    The collective uses the autopilot's *belief* (its hover parameter, linear in thrust); the
    vertical velocity integrator absorbs the difference to the true curve, as on the real ones.
    """

    def __init__(self, vehicle: Vehicle, hover_param: Callable[[], float], tilt_max_rad: float = 0.6):
        self.v = vehicle
        self.hover_param = hover_param
        self.tilt_max = tilt_max_rad
        self.kp_xy, self.kv_xy, self.ki_xy = 0.95, 1.8, 0.4
        self.kp_z, self.kv_z, self.ki_z = 1.0, 4.0, 2.0
        self.vmax_xy, self.vmax_up, self.vmax_dn = 5.0, 3.0, 1.5
        self.i_xy = [0.0, 0.0]
        self.i_z = 0.0
        self._vel_prev: tuple[float, float] | None = None
        self._acc_f = [0.0, 0.0]

    def reset(self, keep_z: bool = False) -> None:
        """Zero the integrators; keep_z keeps the vertical one (a bumpless hand-over of the
        collective, as ArduPilot's init_z_controller does on a mode change)."""
        self.i_xy = [0.0, 0.0]
        self._vel_prev = None
        self._acc_f = [0.0, 0.0]
        if not keep_z:
            self.i_z = 0.0

    def _collective(self, dt: float, vz_sp: float, vz: float, az_ff: float = 0.0) -> float:
        """Upward specific force demand (m/s^2) from a vertical-velocity setpoint (NED, m/s)."""
        e = vz_sp - vz
        self.i_z = max(-6.0, min(6.0, self.i_z + self.ki_z * e * dt))
        az = self.kv_z * e + self.i_z + az_ff   # NED down acceleration demand
        g = self.v.p.body.gravity_m_s2
        return max(0.5, min(2.0 * g, g - az))

    def _thrust_norm(self, up_m_s2: float, cos_tilt: float) -> float:
        g = self.v.p.body.gravity_m_s2
        return max(0.05, min(1.0, self.hover_param() * up_m_s2 / g / max(0.5, cos_tilt)))

    def run(self, dt: float, pos_sp: tuple[float, float, float] | None, yaw_sp: float,
            vz_sp: float | None = None, hold_xy: bool = True) -> None:
        """Hold pos_sp (NED, m); vz_sp (m/s, NED) overrides the vertical position loop.
        hold_xy False: level attitude (ArduPilot ALT_HOLD / guided timeout), no horizontal hold."""
        x = self.v.body.x
        pos, vel = (x[0], x[1], x[2]), (x[3], x[4], x[5])
        if vz_sp is None:
            vz_sp = 0.0 if pos_sp is None else self.kp_z * (pos_sp[2] - pos[2])
            vz_sp = max(-self.vmax_up, min(self.vmax_dn, vz_sp))
        up = self._collective(dt, vz_sp, vel[2])
        if hold_xy and pos_sp is not None:
            vn = self.kp_xy * (pos_sp[0] - pos[0])
            ve = self.kp_xy * (pos_sp[1] - pos[1])
            s = math.hypot(vn, ve)
            if s > self.vmax_xy:
                vn, ve = vn * self.vmax_xy / s, ve * self.vmax_xy / s
            en, ee = vn - vel[0], ve - vel[1]
            self.i_xy[0] = max(-2.0, min(2.0, self.i_xy[0] + self.ki_xy * en * dt))
            self.i_xy[1] = max(-2.0, min(2.0, self.i_xy[1] + self.ki_xy * ee * dt))
            an = self.kv_xy * en + self.i_xy[0]
            ae = self.kv_xy * ee + self.i_xy[1]
            lim = up * math.tan(self.tilt_max)
            a = math.hypot(an, ae)
            if a > lim:
                an, ae = an * lim / a, ae * lim / a
        else:
            an = ae = 0.0
        # body z (down) along -(specific force): f = (an, ae, -up) -> b3 = (-an, -ae, up)/|.|
        n = math.sqrt(an * an + ae * ae + up * up)
        b3 = (-an / n, -ae / n, up / n)
        q = q_from_b3_yaw(b3, yaw_sp)
        cos_tilt = b3[2]
        self.v.set_attitude(q, self._thrust_norm(n, 1.0) if hold_xy else self._thrust_norm(up, cos_tilt))

    def thrust_for_climb(self, dt: float, vz_sp: float) -> float:
        """Collective (0..1) that tracks a vertical velocity (NED, m/s) at the current tilt."""
        x = self.v.body.x
        up = self._collective(dt, vz_sp, x[5])
        cos_tilt = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])
        return self._thrust_norm(up, cos_tilt)

    def track(self, dt: float, pos_sp: tuple[float | None, float | None, float | None],
              vel_ff: tuple[float | None, float | None, float | None], yaw_sp: float,
              g: CascadeGains, est_error_ned_m: tuple[float, float, float] | list[float] = (0.0, 0.0, 0.0),
              vel_error_ned_m_s: tuple[float, float, float] | list[float] = (0.0, 0.0, 0.0)) -> None:
        """External position / velocity setpoints (SET_POSITION_TARGET_LOCAL_NED), PX4's
        PositionControl structure: per axis v_sp = kp (p_sp - p) + v_ff (either term may be
        absent; both absent: v_sp = 0), limited to g.vmax_*; velocity PID -> acceleration;
        thrust vector tilted at most g.tilt_max_rad. NED, m, m/s, rad.
        p and v are the autopilot's estimate (`estimated_state`: what its telemetry reports):
        external setpoints are in the estimate's frame, so the vehicle settles where its
        estimate equals the setpoint, as a real one does."""
        pos, vel = estimated_state(self.v, est_error_ned_m, vel_error_ned_m_s)
        vs = [0.0, 0.0, 0.0]
        for i in range(3):
            k = g.kp_xy if i < 2 else g.kp_z
            if pos_sp[i] is not None:
                vs[i] += k * (pos_sp[i] - pos[i])
            if vel_ff[i] is not None:
                vs[i] += vel_ff[i]
        s = math.hypot(vs[0], vs[1])
        if s > g.vmax_xy:
            vs[0], vs[1] = vs[0] * g.vmax_xy / s, vs[1] * g.vmax_xy / s
        vs[2] = max(-g.vmax_up, min(g.vmax_dn, vs[2]))
        # vertical: velocity PI -> upward specific force (the shared vertical integrator)
        e_z = vs[2] - vel[2]
        self.i_z = max(-6.0, min(6.0, self.i_z + g.ki_z * e_z * dt))
        grav = self.v.p.body.gravity_m_s2
        up = max(0.5, min(2.0 * grav, grav - (g.kv_z * e_z + self.i_z)))
        # measured horizontal acceleration, low-passed, for the derivative term
        if self._vel_prev is None or dt <= 0.0:
            acc = (0.0, 0.0)
        else:
            acc = ((vel[0] - self._vel_prev[0]) / dt, (vel[1] - self._vel_prev[1]) / dt)
        self._vel_prev = (vel[0], vel[1])
        a_f = 1.0 - math.exp(-2.0 * math.pi * ACC_FILTER_HZ * dt) if dt > 0.0 else 0.0
        self._acc_f[0] += a_f * (acc[0] - self._acc_f[0])
        self._acc_f[1] += a_f * (acc[1] - self._acc_f[1])
        en, ee = vs[0] - vel[0], vs[1] - vel[1]
        lim = up * math.tan(g.tilt_max_rad)
        an = g.kv_xy * en + self.i_xy[0] - g.kd_xy * self._acc_f[0]
        ae = g.kv_xy * ee + self.i_xy[1] - g.kd_xy * self._acc_f[1]
        a = math.hypot(an, ae)
        if a > lim:
            an, ae = an * lim / a, ae * lim / a
        else:
            # integrate only while not saturated (anti-windup, as PX4 does)
            self.i_xy[0] = max(-lim, min(lim, self.i_xy[0] + g.ki_xy * en * dt))
            self.i_xy[1] = max(-lim, min(lim, self.i_xy[1] + g.ki_xy * ee * dt))
        n = math.sqrt(an * an + ae * ae + up * up)
        b3 = (-an / n, -ae / n, up / n)
        self.v.set_attitude(q_from_b3_yaw(b3, yaw_sp), self._thrust_norm(n, 1.0))
