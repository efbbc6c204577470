"""The controller object: law + dynamic extension + mapping to autopilot setpoints + limits
(offboard/control/DERIVATION.md section 6; the law itself, sections 3-4).

Pure: no I/O, clock, randomness or asyncio. dt comes from the observations' own timestamps,
so the same object gives the same commands live, in the SITL and in replay.

Per step: delta1 from the bearings -> law (w1, w2, v) -> thrust extension udot += v dt,
u += udot dt -> rates (lead: Omega_sp = Omega + lead_s w; integrate: Omega_sp += w dt) -> limits.
Limits keep the extension consistent (no wind-up): when thrust saturates u is clamped and udot
zeroed; when a rate saturates the integrated setpoint is clamped; past the tilt limit the rate
component that tilts further is removed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.control.backstepping import LawGains, centroid_error, law
from offboard.control.disturbance import DisturbanceEstimator
from offboard.control.estimator import ThrustEstimator
from offboard.control.features import desired_bearings_ned
from offboard.control.nested import NestedSwitch, smoothstep5
from offboard.control.params import ControllerParams
from offboard.control.relative import RelativeEstimator
from offboard.control.view import VIEW_MARGIN_DEG, view_limit
from offboard.frames import mat_t_vec, mat_vec, quat_to_rot
from offboard.safety.envelope import WIRE_MARGIN
from offboard.types import (SAT_RATE, SAT_THRUST_HIGH, SAT_THRUST_LOW, SAT_THRUST_RATE, SAT_TILT,
                            Command, ControllerStatus, Observation, Vec3)

SAT_VIEW = 32   # the visibility limit (offboard/control/view.py) removed a rotation


@dataclass(slots=True)
class ControllerState:
    """Everything the controller remembers between steps."""

    t_s: float | None = None
    u_n: float = 0.0
    udot_n_s: float = 0.0
    rate_sp_frd_rad_s: Vec3 = (0.0, 0.0, 0.0)
    thrust_norm_sent: float = 0.0
    rate_filt_frd_rad_s: Vec3 | None = None
    engaged: bool = False
    blend_from_ned: Vec3 | None = None     # the measured centroid at engagement (NED)
    blend_t0_s: float | None = None


class Controller:
    """Visual-servo controller for one parameter set. Call reset() when servoing begins.

    params: a ControllerParams, or any object with a `controller_params()` method returning
    one (the configuration layer's Config has it), so callers may pass their config.
    hover_thrust_norm: the autopilot's hover parameter (0..1); None: params' fallback.
    """

    def __init__(self, params, hover_thrust_norm: float | None = None):
        if not isinstance(params, ControllerParams):
            params = params.controller_params()
        self.params: ControllerParams = params
        lp, tp = params.law, params.target
        self.gains = LawGains(lp.mass_kg, lp.k1, lp.k2, lp.k3, lp.k4)
        self.weights = tp.weights
        pbar = desired_bearings_ned(tp.points_ned_m, tp.desired_pos_ned_m)
        self.sstar_ned: Vec3 = tuple(sum(a * p[i] for a, p in zip(self.weights, pbar)) for i in range(3))  # type: ignore[assignment]
        self.nested = NestedSwitch(tp.nested, tp.points_ned_m, tp.desired_pos_ned_m, tp.optical_axis_ned) \
            if tp.nested is not None else None
        self.cond_ned: Vec3 | None = (1.0, 1.0, lp.depth_gain) if lp.feature == "conditioned" else None
        hover = hover_thrust_norm or params.hover_thrust_norm
        self.estimator = ThrustEstimator(hover, lp.mass_kg, params.estimator, slope_seed=params.slope_seed_m_s2)
        dp = params.disturbance
        self.disturbance = DisturbanceEstimator(dp, lp.mass_kg, lp.k1, lp.k2, lp.k3) if dp.enabled else None
        rp = params.relative
        self.relative = RelativeEstimator(rp, tp.points_ned_m) if rp.mode != "autopilot" else None
        self._tilt_max = math.radians(params.limits.max_tilt_deg)
        # the optical axis in the body frame (TargetParams holds it for the level vehicle at
        # yaw 0, where NED and FRD coincide); no view limit for an all-round camera
        self._view_axis_frd: Vec3 = tp.optical_axis_ned
        fov = tp.fov_deg
        self._view_max = self._view_max_cfg = math.radians(fov / 2.0 - VIEW_MARGIN_DEG) if fov < 360.0 else None
        # the envelope pulled in by the wire gate's float32 margin, so that what this sends
        # passes offboard.safety.envelope.clamp_to_envelope unchanged (the gate is a net)
        lim = params.limits
        # (twice the margin for the rate norm: rescaling to it can land one ulp above)
        self._rate_max = lim.max_rate_rad_s * (1.0 - 2.0 * WIRE_MARGIN)
        self._yaw_rate_max = lim.max_yaw_rate_rad_s * (1.0 - WIRE_MARGIN)
        self._thrust_lo = lim.thrust_min_norm + WIRE_MARGIN
        self._thrust_hi = lim.thrust_max_norm - WIRE_MARGIN
        self.state = ControllerState(thrust_norm_sent=hover)

    # ------------------------------------------------------------------------------------
    def set_hover_seed(self, hover_thrust_norm: float) -> None:
        """Re-seed the thrust model from the autopilot's hover parameter (resets the estimate)."""
        est = self.estimator
        if est.seed_slope == self.gains.gravity_m_s2 / est.seed_hover:
            est.seed_slope = self.gains.gravity_m_s2 / hover_thrust_norm
        est.seed_hover = hover_thrust_norm
        est.reset()
        self.state.thrust_norm_sent = hover_thrust_norm

    def set_reference(self, sstar_ned: Vec3, cond_ned: Vec3 | None, ref_vel_ned_m_s: Vec3 | None = None,
                      view_limit: bool = True) -> None:
        """Move the goal centroid s* (NED) and the feature's NED scaling diag(cond_ned) (None:
        the plain centroid): the landing's moving reference (DERIVATION.md section 11).
        ref_vel_ned_m_s: the desired camera position's velocity, fed forward (the law acts on
        the velocity relative to it); view_limit False while the bearings come from the
        estimate, not from a camera."""
        self.sstar_ned, self.cond_ned, self.ref_vel_ned = sstar_ned, cond_ned, ref_vel_ned_m_s
        self._view_max = self._view_max_cfg if view_limit else None

    ref_vel_ned: Vec3 | None = None

    def reset(self, obs: Observation | None = None, thrust_n: float | None = None) -> None:
        """Start servoing: u at hover (m g) or a given thrust, udot = 0, rate setpoint = measured."""
        s = self.state
        s.t_s = obs.t_s if obs is not None else None
        s.u_n = thrust_n if thrust_n is not None else self.gains.mass_kg * self.gains.gravity_m_s2
        s.udot_n_s = 0.0
        s.rate_sp_frd_rad_s = obs.rate_frd_rad_s if obs is not None else (0.0, 0.0, 0.0)
        s.thrust_norm_sent = self.estimator.hover_norm
        s.rate_filt_frd_rad_s = obs.rate_frd_rad_s if obs is not None else None
        s.engaged = True
        s.blend_from_ned = s.blend_t0_s = None
        if self.disturbance is not None:
            self.disturbance.reset()
        if self.relative is not None:
            self.relative.reset()
        if self.nested is not None:
            self.nested.reset()

    # ------------------------------------------------------------------------------------
    def step(self, obs: Observation) -> tuple[Command, ControllerStatus]:
        """One control step. Needs obs.bearings_frd; the runtime's safety gate has checked the
        sample is finite and fresh. Never raises: a failure inside becomes a level-hold command
        with status.extra['fault'] set."""
        try:
            return self._step(obs)
        except Exception as exc:  # noqa: BLE001 - per-tick code must not raise
            return self.hold_command(obs, fault=f"{type(exc).__name__}: {exc}")

    def _step(self, obs: Observation) -> tuple[Command, ControllerStatus]:
        s = self.state
        p = self.params
        mp = p.mapping
        if not s.engaged:
            self.reset(obs)
        dt = mp.max_dt_s if s.t_s is None else obs.t_s - s.t_s
        if dt > mp.max_dt_s:
            dt = mp.max_dt_s
        elif not dt > 0.0:
            dt = 0.0
        s.t_s = obs.t_s
        R = quat_to_rot(obs.q_wxyz)
        rel = self.relative
        if rel is None:
            vel_est = vel_ned = obs.vel_ned_m_s
        else:  # the camera's velocity relative to the target, from bearings and IMU (relative.py)
            rel.update(obs.t_s, R, obs.accel_frd_m_s2, obs.bearings_frd, obs.vel_ned_m_s, obs.bearings_capture)
            vel_est = vel_ned = rel.velocity(obs.vel_ned_m_s)
        rv = self.ref_vel_ned
        if rv is not None:   # a moving reference: the velocity relative to it (set_reference)
            vel_ned = (vel_ned[0] - rv[0], vel_ned[1] - rv[1], vel_ned[2] - rv[2])
        vel_frd = mat_t_vec(R, vel_ned)
        rate = obs.rate_frd_rad_s
        fc = mp.rate_filter_hz
        if fc > 0.0:
            # gyro noise (+-0.1 rad/s on PX4) would pass straight into w through delta4's
            # c4 u (Omega x e3) term and, with the lead mapping, into the setpoint
            rf = s.rate_filt_frd_rad_s
            if rf is None or not (math.isfinite(rf[0]) and math.isfinite(rf[1]) and math.isfinite(rf[2])):
                rf = rate
            else:
                a = 1.0 - math.exp(-2.0 * math.pi * fc * dt)
                rf = (rf[0] + a * (rate[0] - rf[0]), rf[1] + a * (rate[1] - rf[1]), rf[2] + a * (rate[2] - rf[2]))
            s.rate_filt_frd_rad_s = rf
            rate = rf
        est = self.estimator
        acc = obs.accel_frd_m_s2
        if acc is not None:
            est.update_imu(obs.t_s, s.thrust_norm_sent, acc[2])
        if obs.bearings_frd is None:
            return self.hold_command(obs, fault="target not seen")
        nested = self.nested
        if nested is not None:  # the weights and goal blend from the big marker to the small one
            self.weights, self.sstar_ned = nested.update(obs.t_s, obs.bearings_frd)
        d1 = centroid_error(R, obs.bearings_frd, self.weights, self._goal_centroid(R, obs), self.cond_ned)
        dist = self.disturbance
        if dist is not None:  # the law's force takes the disturbance estimate (disturbance.py)
            d1 = dist.shifted_delta1(R, d1)
        w1, w2, v, d1, d2, d3, d4, L = law(self.gains, R, rate, vel_frd, d1, s.u_n, s.udot_n_s)
        if dist is not None:
            w1, w2, v, d1, d2, L = dist.finish(R, dt, s.u_n, w1, w2, v, d1, d2, d3, d4, adapt=not self._blending(obs))
        est.update_adaptive(dt, d2[2] + d3[2] + d4[2], self.gains.k1)
        w3 = -p.law.k_yaw_1_s * rate[2]
        sat = 0
        # the thrust model now: x = h + (u/m - g) / s
        m, g = self.gains.mass_kg, self.gains.gravity_m_s2
        hover, slope = est.hover_norm, est.slope_m_s2
        lim = p.limits
        u_min = m * (g + (lim.thrust_min_norm - hover) * slope)
        u_max = m * (g + (lim.thrust_max_norm - hover) * slope)
        if u_min < 1e-3 * m * g:
            u_min = 1e-3 * m * g  # the law divides by u

        # thrust: dynamic extension, clamped without wind-up
        udot = s.udot_n_s + v * dt
        if udot > lim.max_thrust_rate_n_s:
            udot, sat = lim.max_thrust_rate_n_s, sat | SAT_THRUST_RATE
        elif udot < -lim.max_thrust_rate_n_s:
            udot, sat = -lim.max_thrust_rate_n_s, sat | SAT_THRUST_RATE
        u = s.u_n + udot * dt
        if u > u_max:
            u, sat = u_max, sat | SAT_THRUST_HIGH
            udot = min(udot, 0.0)
        elif u < u_min:
            u, sat = u_min, sat | SAT_THRUST_LOW
            udot = max(udot, 0.0)
        s.u_n, s.udot_n_s = u, udot

        # rates
        if mp.rate_mapping == "lead":
            tau = mp.lead_s
            wx, wy, wz = rate[0] + tau * w1, rate[1] + tau * w2, rate[2] + tau * w3
        else:
            sp = s.rate_sp_frd_rad_s
            wx, wy, wz = sp[0] + w1 * dt, sp[1] + w2 * dt, sp[2] + w3 * dt
        wx, wy, sat = self._tilt(R, wx, wy, sat)
        mr, my = self._rate_max, self._yaw_rate_max
        n2 = math.hypot(wx, wy)
        if n2 > mr:
            wx, wy = wx * mr / n2, wy * mr / n2
            sat |= SAT_RATE
        if wz > my:
            wz, sat = my, sat | SAT_RATE
        elif wz < -my:
            wz, sat = -my, sat | SAT_RATE
        # last, on what will be sent: the view limit only scales the roll/pitch setpoint down,
        # so the tilt and rate limits stay met
        # a point out of the feature (weight 0: below the switch the big marker's, predicted
        # outside the image) must not hold back a rotation
        in_use = obs.bearings_frd if nested is None else nested.weighted_bearings(obs.bearings_frd, self.weights)
        wx, wy, sat = self._view(wx, wy, wz, in_use, sat)
        s.rate_sp_frd_rad_s = (wx, wy, wz)

        thrust_norm = hover + (u / m - g) / slope
        # the envelope once more in normalised units (rounding, model swaps)
        if thrust_norm > self._thrust_hi:
            thrust_norm = self._thrust_hi
        elif thrust_norm < self._thrust_lo:
            thrust_norm = self._thrust_lo
        if not (math.isfinite(wx) and math.isfinite(wy) and math.isfinite(wz) and math.isfinite(thrust_norm)):
            return self.hold_command(obs, fault="non-finite command")
        s.thrust_norm_sent = thrust_norm
        cmd = Command(obs.t_s, (wx, wy, wz), thrust_norm)
        status = ControllerStatus(obs.t_s, d1, d2, d3, d4, L,
                                  u, udot, (w1, w2, w3), v, hover, m * slope, sat,
                                  {"hover_sigma": est.hover_sigma, "hover_adapt": est.h_adapt,
                                   "hover_bounds": est.p.hover_bounds})
        if dist is not None:
            status.extra["disturbance_ned_n"] = dist.d_hat_ned_n
        if nested is not None:
            status.extra["feature_blend"] = nested.sigma
        if rel is not None:
            status.extra["velocity_estimate_ned_m_s"] = vel_est
        return cmd, status

    def _blending(self, obs: Observation) -> bool:
        """True while the engagement blend moves the goal centroid (_goal_centroid)."""
        s, T = self.state, self.params.mapping.engage_blend_s
        return T > 0.0 and s.blend_t0_s is not None and obs.t_s - s.blend_t0_s < T

    def _goal_centroid(self, R, obs: Observation) -> Vec3:
        """s*(t) (NED): from the centroid measured at the first step with bearings to the goal,
        s* + (1 - sigma)(s0 - s*), sigma = 10 r^3 - 15 r^4 + 6 r^5, r = t / engage_blend_s
        (twice continuously differentiable, so the reference's velocity and acceleration start
        and end at zero: DERIVATION.md section 9). After the blend: the goal."""
        T = self.params.mapping.engage_blend_s
        s = self.state
        if not T > 0.0:
            return self.sstar_ned
        if s.blend_t0_s is None:
            sx = sy = sz = 0.0
            for (px, py, pz), a in zip(obs.bearings_frd, self.weights):
                sx, sy, sz = sx + a * px, sy + a * py, sz + a * pz
            s.blend_from_ned = mat_vec(R, (sx, sy, sz))
            s.blend_t0_s = obs.t_s
        r = (obs.t_s - s.blend_t0_s) / T
        s0 = s.blend_from_ned
        if not r < 1.0:
            return self.sstar_ned
        k = 1.0 - smoothstep5(r)
        g = self.sstar_ned
        return (g[0] + k * (s0[0] - g[0]), g[1] + k * (s0[1] - g[1]), g[2] + k * (s0[2] - g[2]))

    def _view(self, wx: float, wy: float, wz: float, bearings_frd, sat: int) -> tuple[float, float, int]:
        if self._view_max is None:
            return wx, wy, sat
        wx, wy, hit = view_limit(wx, wy, wz, bearings_frd, self._view_axis_frd, self._view_max,
                                 self.params.limits.view_time_s)
        return wx, wy, (sat | SAT_VIEW) if hit else sat

    def _tilt(self, R, wx: float, wy: float, sat: int) -> tuple[float, float, int]:
        lim = self.params.limits
        # tilt: d(cos tilt)/dt = gb1*wy - gb2*wx with gb = R^T e3, so the tilting speed is
        # -(gb1*wy - gb2*wx)/sin(tilt). It may not exceed (max - tilt)/tilt_time_s: the vehicle
        # slows its tilting before the limit, since the inner loop overshoots a hard cut by
        # about its lag times the rate (PX4: ~0.1 s of delay plus its roll-off above 2 Hz, from the
        # sine sweeps in its preset; at 2 rad/s that is 11 deg or more)
        gb1, gb2, gb3 = R[6], R[7], R[8]
        sin_t = math.sqrt(gb1 * gb1 + gb2 * gb2)
        if sin_t > 0.02:
            tilt = math.atan2(sin_t, gb3)
            room = self._tilt_max - tilt
            allowed = room / lim.tilt_time_s if lim.tilt_time_s > 0 else (math.inf if room > 0 else 0.0)
            if allowed < 0.0:
                allowed = 0.0
            p_ = (gb1 * wy - gb2 * wx) / sin_t   # = -tilting speed
            if p_ < -allowed:
                k = (-allowed - p_) / sin_t
                wx, wy = wx - k * gb2, wy + k * gb1
                sat |= SAT_TILT
        return wx, wy, sat

    # ------------------------------------------------------------------------------------
    def hold_command(self, obs: Observation | None, fault: str = "") -> tuple[Command, ControllerStatus]:
        """Level, zero-yaw-rate, hover-thrust command (a safe output for any input)."""
        from offboard.safety.envelope import level_hold_command

        est = self.estimator
        cmd = level_hold_command(obs, est.hover_norm, self.params.limits)
        self.state.thrust_norm_sent = cmd.thrust_norm
        z = (0.0, 0.0, 0.0)
        status = ControllerStatus(cmd.t_s, z, z, z, z, float("nan"), self.state.u_n, self.state.udot_n_s,
                                  z, 0.0, est.hover_norm, self.params.law.mass_kg * est.slope_m_s2, 0,
                                  {"fault": fault})
        return cmd, status
