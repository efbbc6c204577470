"""The simulated multirotor: rigid body + thrust curve + motor lag + an autopilot-like inner loop.

Frames and units: NED world, FRD body, SI, radians; quaternions (w, x, y, z) body -> NED.
Thrust acts along body -z. Everything is plain floats and seeded `random.Random` (no global
random state, no numpy): `step` runs at 1 kHz, and numpy's per-call overhead on 3-vectors
would cost more than the arithmetic.

Inner loop (what both autopilots run under every mode):
  setpoint --(input shaping: first-order time constant, then rate slew limit)--> rate_ff
  [attitude mode] rate_cmd = rate_ff + K_att * attitude error (target integrated from rate_ff,
                  as ArduPilot integrates body-rate requests; or set by a position controller)
  [rate mode]     rate_cmd = rate_ff (PX4 offboard body rates)
  angular accel command = Kp (rate_cmd - rate) + Ki int(...) - Kd d(rate)/dt, clipped to the
  axis authority, then a first-order motor lag turns it into the applied torque.
Collective: normalised thrust x in 0..1 -> first-order motor lag -> thrust_n = m g (x / h)^p,
with h the throttle that truly hovers and p the curve exponent (p < 1: the local gain near
hover is p g / h, below the linear-through-zero g / h).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, fields, replace

from offboard.frames import quat_mul, quat_normalize
from offboard.types import Quat, Vec3
from sitl.dynamics import BodyParams, RigidBody

PHYSICS_DT_S = 0.001


@dataclass(frozen=True, slots=True)
class AxisLoop:
    """One body axis of the inner loop.

    kp_1_s: angular-acceleration command per rad/s of rate error (1/s).
    ki_1_s2: integral gain (1/s^2). kd: derivative on measured rate (dimensionless).
    k_att_1_s: attitude-error gain (rad/s per rad) used in attitude mode.
    acc_max_rad_s2: authority (torque limit / inertia). tau_motor_s: torque lag.
    slew_rad_s2: input shaping of the rate request (inf = none; ArduPilot's ATC_ACCEL_x_MAX).
    input_tc_s: first-order time constant of the rate request before the slew limit (0 = none;
    ArduPilot's input_shaping_ang_vel time constant; PX4 offboard rates have none).
    """

    kp_1_s: float = 20.0
    ki_1_s2: float = 0.0
    kd: float = 0.0
    k_att_1_s: float = 6.0
    acc_max_rad_s2: float = 40.0
    tau_motor_s: float = 0.02
    slew_rad_s2: float = math.inf
    input_tc_s: float = 0.0


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Physical and inner-loop parameters of one simulated airframe (see module docstring).

    hover_throttle: normalised throttle that truly hovers (before `hover_error`).
    thrust_exponent: p of thrust = m g (x / h)^p. tau_thrust_s: collective motor lag.
    setpoint_delay_s: latency from a setpoint's arrival to the inner loop (link + scheduling).
    drag_n_per_m_s: linear aerodynamic drag against the air-relative velocity.
    wind_ned_m_s / gust_std_m_s / gust_tau_s: mean wind and a first-order gust process.
    gyro_noise_std_rad_s / accel_noise_std_m_s2: white noise per axis on reported IMU values.
    pos_wander_std_m (horizontal, vertical) / pos_wander_tau_s: the position estimate's error
    (an Ornstein-Uhlenbeck process) that telemetry carries and the truth does not.
    crash_speed_m_s / crash_tilt_rad: ground impacts beyond either are crashes.
    """

    body: BodyParams = BodyParams()
    hover_throttle: float = 0.476
    thrust_exponent: float = 0.95
    tau_thrust_s: float = 0.03
    setpoint_delay_s: float = 0.0
    roll: AxisLoop = AxisLoop()
    pitch: AxisLoop = AxisLoop()
    yaw: AxisLoop = AxisLoop(kp_1_s=5.0, k_att_1_s=3.0, acc_max_rad_s2=8.0)
    drag_n_per_m_s: float = 0.25
    wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0
    gust_tau_s: float = 2.0
    gyro_noise_std_rad_s: Vec3 = (0.0, 0.0, 0.0)
    accel_noise_std_m_s2: Vec3 = (0.0, 0.0, 0.0)
    pos_wander_std_m: tuple[float, float] = (0.0, 0.0)
    pos_wander_tau_s: float = 4.0
    crash_speed_m_s: float = 3.0
    crash_tilt_rad: float = 1.0
    max_tilt_error_rad: float = 0.8

    def with_overrides(self, **kw: object) -> "VehicleParams":
        """Copy with fields replaced; unknown names raise ValueError naming the key."""
        names = {f.name for f in fields(self)}
        for k in kw:
            if k not in names:
                raise ValueError(f"unknown vehicle parameter {k!r}; known: {sorted(names)}")
        return replace(self, **kw)  # type: ignore[arg-type]


class Vehicle:
    """Rigid body + inner loop + ground contact, stepped at PHYSICS_DT_S.

    Setpoints: `set_rates(rate_frd_rad_s, thrust_norm)` (rate mode) or
    `set_attitude(q_wxyz, thrust_norm, rate_ff)` / `integrate_rates(rate_ff, thrust_norm)`
    (attitude mode). `motors_on=False` (disarmed) gives zero thrust and torque.
    """

    def __init__(self, params: VehicleParams, seed: int = 0,
                 pos_ned_m: Vec3 = (0.0, 0.0, 0.0), hover_error: float = 0.0,
                 yaw_rad: float = 0.0):
        self.p = params
        self.rng = random.Random(seed)
        q0 = (math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2))
        self.body = RigidBody(params.body, pos_ned_m=pos_ned_m, q_wxyz=q0)
        self.ground_d_m = pos_ned_m[2]
        self.hover_true = params.hover_throttle * (1.0 + hover_error)
        self._g = params.body.gravity_m_s2
        self._weight_n = params.body.mass_kg * self._g
        self._thrust_scale_n = self._weight_n / self.hover_true ** params.thrust_exponent
        ax = (params.roll, params.pitch, params.yaw)
        # the constants `step` reads, one tuple (roll, pitch, yaw) each, computed once here
        self._kp = tuple(a.kp_1_s for a in ax)
        self._ki = tuple(a.ki_1_s2 for a in ax)
        self._kd = tuple(a.kd for a in ax)
        self._katt = tuple(a.k_att_1_s for a in ax)
        self._amax = tuple(a.acc_max_rad_s2 for a in ax)
        self._integ_max = tuple(0.3 * a.acc_max_rad_s2 for a in ax)
        self._alpha_m = tuple(PHYSICS_DT_S / (a.tau_motor_s + PHYSICS_DT_S) for a in ax)
        self._slew = tuple(a.slew_rad_s2 * PHYSICS_DT_S for a in ax)
        # exact discretisation of 1 / (tc s + 1) at 1 kHz (Euler would lose ~0.5 ms of lag)
        self._alpha_in = tuple(1.0 - math.exp(-PHYSICS_DT_S / a.input_tc_s) if a.input_tc_s > 0 else 1.0
                               for a in ax)
        self._inertia = params.body.inertia_kg_m2
        self._alpha_t = PHYSICS_DT_S / (params.tau_thrust_s + PHYSICS_DT_S)
        self._thrust_expo = params.thrust_exponent
        self._tilt_lim = params.max_tilt_error_rad
        self._neg_drag = -params.drag_n_per_m_s
        # state of the inner loop
        self.motors_on = False
        self.attitude_mode = False
        self.rate_sp: list[float] = [0.0, 0.0, 0.0]   # requested (after delay)
        self.rate_ff: list[float] = [0.0, 0.0, 0.0]   # after input shaping
        self.integrate_target = False
        self.q_target: Quat = q0
        self.thrust_sp = 0.0
        self.thrust_state = 0.0          # lagged normalised throttle
        self.thrust_n = 0.0
        self._acc = [0.0, 0.0, 0.0]      # applied angular acceleration (after lag)
        self._integ = [0.0, 0.0, 0.0]
        self._prev_rate = [0.0, 0.0, 0.0]
        self._delay_q: list[tuple[float, tuple]] = []
        self._delay = params.setpoint_delay_s
        self.t_s = 0.0
        # environment
        self.wind_ned_m_s = list(params.wind_ned_m_s)
        self._gust = [0.0, 0.0, 0.0]
        self.on_ground = True
        self.crashed = False
        self._sf_in: tuple | None = None

    # --- setpoints ---------------------------------------------------------------------
    def _queue(self, item: tuple) -> None:
        if self._delay > 0.0:
            self._delay_q.append((self.t_s + self._delay, item))
        else:
            self._apply(item)

    def _apply(self, item: tuple) -> None:
        """("rate", rates, thrust) | ("integ", rates, thrust) | ("att", q, thrust, rate_ff)."""
        kind = item[0]
        if kind == "integ" and not (self.attitude_mode and self.integrate_target):
            self.q_target = self.body.q_wxyz   # integration starts from the attitude of now
        elif kind == "att":
            self.q_target = item[1]
        self.attitude_mode = kind != "rate"
        self.integrate_target = kind == "integ"
        self.rate_sp[:] = item[3] if kind == "att" else item[1]
        self.thrust_sp = item[2]

    def set_rates(self, rate_frd_rad_s: Vec3, thrust_norm: float) -> None:
        """Rate mode: track body rates (rad/s, FRD) directly (PX4 offboard body rates)."""
        self._queue(("rate", rate_frd_rad_s, thrust_norm))

    def integrate_rates(self, rate_frd_rad_s: Vec3, thrust_norm: float) -> None:
        """Attitude mode with the target integrated from body rates (ArduPilot type_mask 128)."""
        self._queue(("integ", rate_frd_rad_s, thrust_norm))

    def set_attitude(self, q_wxyz: Quat, thrust_norm: float,
                     rate_ff: Vec3 = (0.0, 0.0, 0.0)) -> None:
        """Attitude mode: hold q_wxyz (body -> NED) with a rate feed-forward (rad/s, FRD)."""
        self._queue(("att", q_wxyz, thrust_norm, rate_ff))

    def reset_loop(self) -> None:
        """Forget integrators and targets (on arming/disarming)."""
        self._integ = [0.0, 0.0, 0.0]
        self.rate_ff = [0.0, 0.0, 0.0]
        self.rate_sp = [0.0, 0.0, 0.0]
        self.q_target = self.body.q_wxyz
        self._delay_q.clear()

    # --- thrust model --------------------------------------------------------------------
    def thrust_n_of(self, throttle: float) -> float:
        """Steady-state thrust (N) of a normalised throttle 0..1."""
        x = min(1.0, max(0.0, throttle))
        return self._thrust_scale_n * x ** self.p.thrust_exponent
    # --- one physics step ------------------------------------------------------------------
    def step(self) -> None:
        """Advance PHYSICS_DT_S: inner loop, motors, environment, RK4, ground contact.

        Written out per axis in locals, on constants prepared in __init__: this runs at 1 kHz
        and its cost sets the lockstep speed."""
        dt = PHYSICS_DT_S
        if self._delay_q:
            t = self.t_s + 1e-9
            q = self._delay_q
            while q and q[0][0] <= t:
                self._apply(q.pop(0)[1])
        body = self.body
        x = body.x
        p_, q_, r_ = x[10], x[11], x[12]
        acc = self._acc
        prev = self._prev_rate
        if self.motors_on:
            ff = self.rate_ff
            sp0, sp1, sp2 = self.rate_sp
            s0, s1, s2 = self._slew
            g0, g1, g2 = self._alpha_in
            f0, f1, f2 = ff
            d = (sp0 - f0) * g0
            f0 += d if -s0 <= d <= s0 else (s0 if d > 0 else -s0)
            d = (sp1 - f1) * g1
            f1 += d if -s1 <= d <= s1 else (s1 if d > 0 else -s1)
            d = (sp2 - f2) * g2
            f2 += d if -s2 <= d <= s2 else (s2 if d > 0 else -s2)
            ff[0], ff[1], ff[2] = f0, f1, f2
            if self.attitude_mode:
                w, qx, qy, qz = x[6], x[7], x[8], x[9]
                integrate = self.integrate_target
                tw, tx, ty, tz = self.q_target
                if integrate:
                    a, b, c = f0 * 0.5 * dt, f1 * 0.5 * dt, f2 * 0.5 * dt
                    tw, tx, ty, tz = (tw - tx * a - ty * b - tz * c, tx + tw * a + ty * c - tz * b,
                                      ty + tw * b + tz * a - tx * c, tz + tw * c + tx * b - ty * a)
                    n = 1.0 / math.sqrt(tw * tw + tx * tx + ty * ty + tz * tz)
                    tw, tx, ty, tz = tw * n, tx * n, ty * n, tz * n
                    self.q_target = (tw, tx, ty, tz)
                # body-frame error quaternion q^-1 * q_target, as a rotation vector (small angle)
                ew = w * tw + qx * tx + qy * ty + qz * tz
                ex = w * tx - qx * tw - qy * tz + qz * ty
                ey = w * ty + qx * tz - qy * tw - qz * tx
                ez = w * tz - qx * ty + qy * tx - qz * tw
                k = 2.0 if ew >= 0.0 else -2.0
                ex, ey, ez = k * ex, k * ey, k * ez
                en2 = ex * ex + ey * ey + ez * ez
                lim = self._tilt_lim
                if en2 > lim * lim and integrate:
                    # ArduPilot-like: the integrated target may not run away from the vehicle
                    k = lim / math.sqrt(en2)
                    ex, ey, ez = ex * k, ey * k, ez * k
                    self.q_target = quat_mul((w, qx, qy, qz), quat_normalize((1.0, ex * 0.5, ey * 0.5, ez * 0.5)))
                ka0, ka1, ka2 = self._katt
                c0, c1, c2 = f0 + ka0 * ex, f1 + ka1 * ey, f2 + ka2 * ez
            else:
                c0, c1, c2 = f0, f1, f2
            e0, e1, e2 = c0 - p_, c1 - q_, c2 - r_
            integ = self._integ
            if not (self.on_ground and self.thrust_n < self._weight_n):
                ki0, ki1, ki2 = self._ki
                m0, m1, m2 = self._integ_max
                i0 = integ[0] + ki0 * e0 * dt
                i1 = integ[1] + ki1 * e1 * dt
                i2 = integ[2] + ki2 * e2 * dt
                integ[0] = m0 if i0 > m0 else (-m0 if i0 < -m0 else i0)
                integ[1] = m1 if i1 > m1 else (-m1 if i1 < -m1 else i1)
                integ[2] = m2 if i2 > m2 else (-m2 if i2 < -m2 else i2)
            kp0, kp1, kp2 = self._kp
            kd0, kd1, kd2 = self._kd
            u0 = kp0 * e0 + integ[0] - kd0 * (p_ - prev[0]) / dt
            u1 = kp1 * e1 + integ[1] - kd1 * (q_ - prev[1]) / dt
            u2 = kp2 * e2 + integ[2] - kd2 * (r_ - prev[2]) / dt
            a0, a1, a2 = self._amax
            u0 = a0 if u0 > a0 else (-a0 if u0 < -a0 else u0)
            u1 = a1 if u1 > a1 else (-a1 if u1 < -a1 else u1)
            u2 = a2 if u2 > a2 else (-a2 if u2 < -a2 else u2)
            am0, am1, am2 = self._alpha_m
            acc0 = acc[0] + am0 * (u0 - acc[0])
            acc1 = acc[1] + am1 * (u1 - acc[1])
            acc2 = acc[2] + am2 * (u2 - acc[2])
            acc[0], acc[1], acc[2] = acc0, acc1, acc2
            thr = self.thrust_sp
            thr = 0.0 if thr < 0.0 else (1.0 if thr > 1.0 else thr)
            ts = self.thrust_state
            ts += self._alpha_t * (thr - ts)
            self.thrust_state = ts
            thrust_n = self._thrust_scale_n * ts ** self._thrust_expo if ts > 0.0 else 0.0
        else:
            acc[0] = acc[1] = acc[2] = acc0 = acc1 = acc2 = 0.0
            self.thrust_state = 0.0
            thrust_n = 0.0
        self.thrust_n = thrust_n
        prev[0], prev[1], prev[2] = p_, q_, r_
        if self.on_ground and thrust_n <= self._weight_n:
            # resting: the ground reaction cancels the weight; no sliding, no tipping
            self._sf_in = None
            body.t_s += dt
            self.t_s += dt
            if p_ or q_ or r_ or x[3] or x[4] or x[5]:
                body.set_state(vel_ned_m_s=(0.0, 0.0, 0.0), rate_frd_rad_s=(0.0, 0.0, 0.0))
            return
        # linear drag against the air; wind and gusts are updated at 100 Hz by `update_env`
        c = self._neg_drag
        wn0, wn1, wn2 = self.wind_ned_m_s
        gu0, gu1, gu2 = self._gust
        f_ext = (c * (x[3] - wn0 - gu0), c * (x[4] - wn1 - gu1), c * (x[5] - wn2 - gu2))
        ix, iy, iz = self._inertia
        body.step(dt, thrust_n, (acc0 * ix, acc1 * iy, acc2 * iz), f_ext)
        self.t_s += dt
        self._sf_in = (thrust_n, f_ext)   # specific force computed only when asked
        if body.x[2] >= self.ground_d_m:
            self._touch_down()
        else:
            self.on_ground = False

    @property
    def last_specific_force_frd(self) -> Vec3:
        """What the accelerometer reads now (m/s^2, FRD): non-gravitational force / mass."""
        sf = self._sf_in
        if sf is None:
            return (0.0, 0.0, -self._g)
        return self.body.specific_force_frd(sf[0], sf[1])

    def _touch_down(self) -> None:
        body = self.body
        x = body.x
        vd = x[5]
        w, qx, qy = x[6], x[7], x[8]
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
        if not self.on_ground and not self.crashed:
            self.crashed = vd > self.p.crash_speed_m_s or tilt > self.p.crash_tilt_rad
        self.on_ground = True
        # cannot fall through: settle level on the ground, keep heading
        yaw = math.atan2(2.0 * (w * x[9] + qx * qy), 1.0 - 2.0 * (qy * qy + x[9] * x[9]))
        body.set_state(pos_ned_m=(x[0], x[1], self.ground_d_m), vel_ned_m_s=(0.0, 0.0, 0.0),
                       q_wxyz=(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)),
                       rate_frd_rad_s=(0.0, 0.0, 0.0))
        if self.attitude_mode and not self.integrate_target:
            return
        self.q_target = body.q_wxyz

    def update_env(self, dt_s: float) -> None:
        """Advance the gust process by dt_s (called at ~100 Hz, not every physics step)."""
        s = self.p.gust_std_m_s
        if s <= 0.0:
            return
        a = dt_s / self.p.gust_tau_s
        k = s * math.sqrt(2.0 * a)
        g = self._gust
        rng = self.rng
        for i in 0, 1, 2:
            g[i] += -a * g[i] + k * rng.gauss(0.0, 1.0)

    @property
    def landed(self) -> bool:
        return self.on_ground and self.thrust_n < self._weight_n

