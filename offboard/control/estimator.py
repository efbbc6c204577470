"""Online thrust-model estimation: hover throttle and local thrust gain.

Two parts, each optional (config [estimator]):

1. IMU estimator (`imu`): a two-state Kalman filter on the accelerometer's specific force
   along body z against the throttle that was sent. Thrust acceleration a_T = -f_z is modelled
   as a_T = c0 + s x_eff, with x_eff the sent throttle through a first-order lag (the motors).
   Both c0 and s random-walk slowly; the hover throttle is h = (g - c0) / s. Without
   excitation s stays near its seed while c0 (hence h at the operating point) still converges,
   which is what the force model needs most.
2. Adaptive term (`adaptive`): hover throttle integrated from the backstepping errors,
   dh/dt = gamma / (k1 m s) * (d2 + d3 + d4)_z. This is the adaptive-backstepping update that
   cancels the hover error's term in dL/dt: with L_a = L + Dt^2 / (2 gamma), Dt = m s (h_true -
   h), dL_a/dt equals the nominal dL/dt (offboard/control/ESTIMATOR.md has the derivation, and
   tests/closed_loop/test_estimator.py checks it on the ideal vehicle).

Pure: plain floats, no clock; dt comes from the observations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class EstimatorParams:
    imu: bool = True
    adaptive: bool = True
    gamma: float = 0.5            # adaptive gain (N^2 per unit storage / s, see ESTIMATOR.md)
    motor_tau_s: float = 0.03     # first-order lag from throttle sent to thrust
    accel_noise_m_s2: float = 1.0  # measurement noise assumed by the Kalman filter (1 sigma)
    c0_walk_m_s2: float = 0.05    # random walk of the intercept, per sqrt(s)
    slope_walk_m_s2: float = 0.05  # random walk of the slope, per sqrt(s)
    slope_sigma0_rel: float = 0.25  # initial uncertainty of the slope, relative to its seed
    hover_sigma0: float = 0.05     # initial uncertainty of the hover throttle
    hover_bounds: tuple[float, float] = (0.05, 0.95)
    slope_bounds_rel: tuple[float, float] = (0.4, 1.6)
    adaptive_max: float = 0.15     # largest correction the adaptive term may apply (throttle)


class ThrustEstimator:
    """Hover throttle (0..1) and thrust slope (m/s^2 per unit throttle) from telemetry."""

    __slots__ = ("p", "g", "mass_kg", "seed_hover", "seed_slope", "c0", "s", "P00", "P01", "P11",
                 "x_eff", "h_adapt", "t_s", "updates", "_last_x")

    def __init__(self, hover_seed: float, mass_kg: float, params: EstimatorParams = EstimatorParams(),
                 slope_seed: float | None = None, gravity_m_s2: float = 9.80665):
        self.p = params
        self.g = gravity_m_s2
        self.mass_kg = mass_kg
        self.seed_hover = hover_seed
        self.seed_slope = slope_seed if slope_seed is not None else gravity_m_s2 / hover_seed
        self.reset()

    def reset(self) -> None:
        s = self.seed_slope
        self.s = s
        self.c0 = self.g - s * self.seed_hover
        ss = (self.p.slope_sigma0_rel * s) ** 2
        # c0 = g - s h: var(c0) = h^2 var(s) + s^2 var(h), cov(c0, s) = -h var(s)
        h = self.seed_hover
        self.P00 = h * h * ss + s * s * self.p.hover_sigma0 ** 2
        self.P01 = -h * ss
        self.P11 = ss
        self.x_eff = self.seed_hover
        self._last_x = self.seed_hover
        self.h_adapt = 0.0
        self.t_s: float | None = None
        self.updates = 0

    # --- outputs ------------------------------------------------------------------------
    @property
    def hover_norm(self) -> float:
        lo, hi = self.p.hover_bounds
        h = (self.g - self.c0) / self.s + self.h_adapt
        return lo if h < lo else hi if h > hi else h

    @property
    def slope_m_s2(self) -> float:
        return self.s

    @property
    def hover_sigma(self) -> float:
        """1-sigma uncertainty of the IMU hover estimate (delta method)."""
        s, h = self.s, (self.g - self.c0) / self.s
        # h = (g - c0)/s: dh/dc0 = -1/s, dh/ds = -h/s
        var = (self.P00 + 2 * h * self.P01 + h * h * self.P11) / (s * s)
        return math.sqrt(var) if var > 0 else 0.0

    # --- updates ------------------------------------------------------------------------
    def update_imu(self, t_s: float, thrust_norm_sent: float, accel_z_frd_m_s2: float) -> None:
        """One accelerometer sample (specific force along body z, m/s^2, FRD) at t_s, with
        the throttle most recently sent. Non-finite input is ignored."""
        if not (math.isfinite(t_s) and math.isfinite(thrust_norm_sent) and math.isfinite(accel_z_frd_m_s2)):
            return
        p = self.p
        if self.t_s is None:
            self.t_s = t_s
            self.x_eff = thrust_norm_sent
            return
        dt = t_s - self.t_s
        if not dt > 0.0:
            return
        if dt > 0.5:
            dt = 0.5
        self.t_s = t_s
        # the motors: x_eff follows the sent throttle with a first-order lag
        a = 1.0 - math.exp(-dt / p.motor_tau_s) if p.motor_tau_s > 0 else 1.0
        self.x_eff += a * (self._last_x - self.x_eff)
        self._last_x = thrust_norm_sent
        if not p.imu:
            return
        # predict: random walk
        self.P00 += p.c0_walk_m_s2 ** 2 * dt
        self.P11 += p.slope_walk_m_s2 ** 2 * dt
        # update with y = c0 + s x
        x = self.x_eff
        y = -accel_z_frd_m_s2
        r = p.accel_noise_m_s2 ** 2
        Ph0 = self.P00 + self.P01 * x
        Ph1 = self.P01 + self.P11 * x
        S = Ph0 + Ph1 * x + r
        k0, k1 = Ph0 / S, Ph1 / S
        e = y - (self.c0 + self.s * x)
        # Huber-like: clip the innovation at 3 sigma, so one bad sample moves the model only a
        # little, yet a model that is truly off still gets pulled back (rejecting would lock it)
        lim = 3.0 * math.sqrt(S)
        if e > lim:
            e = lim
        elif e < -lim:
            e = -lim
        self.c0 += k0 * e
        self.s += k1 * e
        self.P00 -= k0 * Ph0
        self.P01 -= k0 * Ph1
        self.P11 -= k1 * Ph1
        lo, hi = self.p.slope_bounds_rel
        smin, smax = lo * self.seed_slope, hi * self.seed_slope
        if self.s < smin:
            self.s = smin
        elif self.s > smax:
            self.s = smax
        self.updates += 1

    def update_adaptive(self, dt_s: float, d234_z: float, k1: float) -> None:
        """Adaptive-backstepping step: dh/dt = gamma / (k1 m s) * (d2 + d3 + d4)_z."""
        p = self.p
        if not p.adaptive or not (dt_s > 0.0 and math.isfinite(d234_z)):
            return
        self.h_adapt += p.gamma / (k1 * self.mass_kg * self.s) * d234_z * dt_s
        if self.h_adapt > p.adaptive_max:
            self.h_adapt = p.adaptive_max
        elif self.h_adapt < -p.adaptive_max:
            self.h_adapt = -p.adaptive_max
