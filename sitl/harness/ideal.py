"""The ideal closed loop: the rigid body of eqs. 1-4 flown by the controller in process.

Two vehicle models:
- "torque": the paper's setting. The law's w1, w2 are applied as angular accelerations
  (computed torque) and its v drives the thrust's dynamic extension exactly; the law is
  evaluated at every control step on the vehicle's true u, udot.
- "rate": an autopilot-like first-order body-rate loop (time constant rate_tau_s) and an
  optional first-order thrust lag, driven by the Controller's setpoints (rates + normalised
  thrust through its thrust model), i.e. what a real autopilot accepts.
Physics runs at physics_hz (RK4), control at control_hz with its outputs held in between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.config import Config
from offboard.control.backstepping import LawGains, centroid_error, law
from offboard.control.controller import Controller
from offboard.frames import euler_to_quat, mat_t_vec, quat_to_rot, tilt_rad
from offboard.types import Observation, Quat, Vec3
from sitl.camera import SimCamera
from sitl.dynamics import BodyParams, RigidBody


@dataclass
class Trace:
    """Per-control-step samples of a run (lists of floats / tuples)."""

    t_s: list[float] = field(default_factory=list)
    pos_err_m: list[float] = field(default_factory=list)
    L: list[float] = field(default_factory=list)
    tilt_deg: list[float] = field(default_factory=list)
    pos_ned_m: list[Vec3] = field(default_factory=list)
    lost_target: int = 0

    def settle_time_s(self, tol_m: float = 0.05) -> float | None:
        """First time after which the position error stays below tol_m for good."""
        for i in range(len(self.pos_err_m) - 1, -1, -1):
            if self.pos_err_m[i] >= tol_m:
                return self.t_s[i + 1] if i + 1 < len(self.t_s) else None
        return self.t_s[0] if self.t_s else None


class IdealLoop:
    """Rigid body + camera + controller, stepped in lockstep (no MAVLink)."""

    def __init__(self, cfg: Config, start_pos_ned_m: Vec3 = (1.5, -1.0, -3.0),
                 start_q_wxyz: Quat = (1.0, 0.0, 0.0, 0.0), model: str = "torque",
                 rate_tau_s: float = 0.05, thrust_tau_s: float = 0.0,
                 control_hz: float | None = None, physics_hz: float = 1000.0,
                 camera_fov_deg: float | None = None, noise_rad: float | None = None, seed: int = 0,
                 true_hover_norm: float | None = None, true_slope_m_s2: float | None = None,
                 hover_param_norm: float | None = None, imu: bool = False):
        if model not in ("torque", "rate"):
            raise ValueError(f"model must be 'torque' or 'rate', got {model!r}")
        self.cfg = cfg
        self.model = model
        m = cfg.vehicle.mass_kg
        self.body = RigidBody(BodyParams(mass_kg=m, inertia_kg_m2=(0.01 * m, 0.01 * m, 0.02 * m)),
                              pos_ned_m=start_pos_ned_m, q_wxyz=start_q_wxyz)
        self.camera = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg,
                                cfg.camera.fov_deg if camera_fov_deg is None else camera_fov_deg,
                                cfg.camera.noise_rad if noise_rad is None else noise_rad, seed)
        self.rate_tau_s = rate_tau_s
        self.thrust_tau_s = thrust_tau_s
        self.control_hz = control_hz or cfg.control.rate_hz
        self.physics_dt_s = 1.0 / physics_hz
        self.substeps = max(1, round(physics_hz / self.control_hz))
        self.goal_ned_m = cfg.desired.position_m
        mg = m * self.body.params.gravity_m_s2
        self.u_n, self.udot_n_s = mg, 0.0  # vehicle thrust (torque model: the extension states)
        self.controller = Controller(cfg, hover_thrust_norm=hover_param_norm)
        est = self.controller.estimator
        # the true thrust curve (affine around hover); by default the controller's seed model
        self.true_hover_norm = true_hover_norm if true_hover_norm is not None else est.hover_norm
        self.true_slope_m_s2 = true_slope_m_s2 if true_slope_m_s2 is not None else est.slope_m_s2
        self.imu = imu
        self.La: list[float] = []  # L + (thrust error)^2 / (2 gamma), torque model with hover error
        self.gains = LawGains(m, cfg.gains.k1, cfg.gains.k2, cfg.gains.k3, cfg.gains.k4)
        self.trace = Trace()

    # ------------------------------------------------------------------------------------
    def true_thrust_n(self, thrust_norm: float) -> float:
        m = self.cfg.vehicle.mass_kg
        return m * (self.body.params.gravity_m_s2 + self.true_slope_m_s2 * (thrust_norm - self.true_hover_norm))

    def observation(self) -> Observation:
        b = self.body
        acc = b.specific_force_frd(self.u_n) if self.imu else None
        return Observation(b.t_s, b.q_wxyz, b.rate_frd_rad_s, b.vel_ned_m_s,
                           self.camera.observe(b.pos_ned_m, b.q_wxyz), b.pos_ned_m, acc)

    def _record(self, L: float) -> None:
        b, gl, tr = self.body, self.goal_ned_m, self.trace
        p = b.pos_ned_m
        tr.t_s.append(b.t_s)
        tr.pos_err_m.append(math.dist(p, gl))
        tr.L.append(L)
        tr.tilt_deg.append(math.degrees(tilt_rad(b.q_wxyz)))
        tr.pos_ned_m.append(p)

    def run(self, duration_s: float, stop_when_error_below_m: float | None = None) -> Trace:
        steps = int(round(duration_s * self.control_hz))
        if self.model == "torque":
            self._run_torque(steps, stop_when_error_below_m)
        else:
            self._run_rate(steps, stop_when_error_below_m)
        return self.trace

    def _run_torque(self, steps: int, stop_below: float | None) -> None:
        b, cfg, gains = self.body, self.cfg, self.gains
        ix, iy, iz = b.params.inertia_kg_m2
        ctl = self.controller
        h = self.physics_dt_s
        m_s = self.cfg.vehicle.mass_kg * self.true_slope_m_s2
        for _ in range(steps):
            obs = self.observation()
            if obs.bearings_frd is None:
                self.trace.lost_target += 1
                w1 = w2 = v = 0.0
                L = float("nan")
            else:
                R = quat_to_rot(obs.q_wxyz)
                vel_frd = mat_t_vec(R, obs.vel_ned_m_s)
                d1 = centroid_error(R, obs.bearings_frd, ctl.weights, ctl.sstar_ned, ctl.cond_ned)
                out = law(gains, R, obs.rate_frd_rad_s, vel_frd, d1, self.u_n, self.udot_n_s)
                w1, w2, v, L = out.w1, out.w2, out.v, out.L
                est = ctl.estimator
                # thrust error Dt = u - u_true = m s (h_true - h) (ESTIMATOR.md)
                dt_ = m_s * (self.true_hover_norm - est.hover_norm)
                self.La.append(L + (dt_ * dt_ / (2 * est.p.gamma) if est.p.gamma > 0 else 0.0))
                est.update_adaptive(1.0 / self.control_hz, out.delta2[2] + out.delta3[2] + out.delta4[2], gains.k1)
            self._record(L)
            if stop_below is not None and self.trace.pos_err_m[-1] < stop_below:
                return
            for _ in range(self.substeps):
                p, q, r = b.rate_frd_rad_s
                w3 = -cfg.gains.k_yaw * r
                # computed torque: Omegadot = w exactly
                tx = ix * w1 - (q * iz * r - r * iy * q)
                ty = iy * w2 - (r * ix * p - p * iz * r)
                tz = iz * w3 - (p * iy * q - q * ix * p)
                # the thrust over the step, u(t) = u + udot t + v t^2 / 2, averaged
                u_avg = self.u_n + self.udot_n_s * h / 2 + v * h * h / 6
                # the vehicle's real thrust differs from the law's u by the hover error
                u_avg -= m_s * (self.true_hover_norm - ctl.estimator.hover_norm)
                b.step(h, u_avg, (tx, ty, tz))
                self.u_n += self.udot_n_s * h + 0.5 * v * h * h
                self.udot_n_s += v * h

    def _run_rate(self, steps: int, stop_below: float | None) -> None:
        b = self.body
        ix, iy, iz = b.params.inertia_kg_m2
        ctl = self.controller
        h = self.physics_dt_s
        tau = self.rate_tau_s
        ttau = self.thrust_tau_s
        first = True
        for _ in range(steps):
            obs = self.observation()
            if obs.bearings_frd is None:
                self.trace.lost_target += 1
            if first:
                ctl.reset(obs)
                first = False
            cmd, status = ctl.step(obs)
            self._record(status.L)
            if stop_below is not None and self.trace.pos_err_m[-1] < stop_below:
                return
            u_cmd = self.true_thrust_n(cmd.thrust_norm)
            sx, sy, sz = cmd.rate_frd_rad_s
            for _ in range(self.substeps):
                p, q, r = b.rate_frd_rad_s
                # first-order rate loop: Omegadot = (Omega_sp - Omega) / tau
                tx = ix * (sx - p) / tau - (q * iz * r - r * iy * q)
                ty = iy * (sy - q) / tau - (r * ix * p - p * iz * r)
                tz = iz * (sz - r) / tau - (p * iy * q - q * ix * p)
                if ttau > 0.0:
                    self.u_n += (u_cmd - self.u_n) * (1.0 - math.exp(-h / ttau))
                else:
                    self.u_n = u_cmd
                b.step(h, self.u_n, (tx, ty, tz))


def start_attitude(tilt_deg: float, yaw_deg: float, tilt_dir_deg: float = 0.0) -> Quat:
    """An attitude with the given yaw and a tilt of tilt_deg about a horizontal axis."""
    t = math.radians(tilt_deg)
    d = math.radians(tilt_dir_deg)
    return euler_to_quat(t * math.cos(d), t * math.sin(d), math.radians(yaw_deg))
