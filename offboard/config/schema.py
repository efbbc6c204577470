"""The parameter schema: every parameter declared once with its default, unit, range and doc.

Sections: vehicle, target, desired, gains, limits, control, estimator, camera, safety, land. The
defaults here are the values in offboard/default.toml, which documents each parameter; a test
keeps the two identical. Validation of user input against these declarations is in
validation.py, the TOML layering (defaults, autopilot preset, --config) in layering.py.
`Config.controller_params()` / `gain_check_params()` / `baseline_params()` build the core's
typed parameters (offboard/control/params.py, offboard/baselines/params.py): the core never
sees a Config.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from offboard.baselines.params import BaselineParams
from offboard.control.disturbance import DisturbanceParams
from offboard.control.estimator import EstimatorParams
from offboard.control.nested import NestedParams, matched_inner_weights
from offboard.control.relative import RelativeParams
from offboard.control.params import (ControllerParams, GainCheckParams, InnerLoopResponse, LawParams,
                                     LimitParams, MappingParams, TargetParams)
from offboard.errors import ConfigError
from offboard.frames import euler_to_quat, quat_to_rot


def P(default, unit: str, doc: str, lo=None, hi=None, choices=None, length=None):
    """Declare a parameter: default, unit, one-line doc, inclusive range or choices."""
    meta = {"unit": unit, "doc": doc, "lo": lo, "hi": hi, "choices": choices, "length": length}
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda d=default: tuple(tuple(x) if isinstance(x, (list, tuple)) else x for x in d), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Vehicle:
    mass_kg: float = P(1.0, "kg", "vehicle mass (the law's m)", 0.01, 500.0)
    hover_thrust_norm: float = P(0.5, "0..1", "fallback hover throttle when the autopilot reports none", 0.05, 0.95)


@dataclass(frozen=True)
class Target:
    points_m: tuple = P(((0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0)),
                        "m, NED", "target points relative to the target centre")
    weights: tuple = P((), "-", "centroid weights alpha_i >= 0 (empty: all 1)")
    marker_size_m: float = P(0.3, "m", "printed side of the marker at each target point (camera images)", 0.005, 10.0)
    nested_size_m: float = P(0.0, "m", "side of a small marker inside the pad (id: the one after the points' markers) whose 4 corners follow points_m as target points (0: none)", 0.0, 10.0)
    nested_centre_m: tuple = P((0.0, 0.0, 0.0), "m, NED", "centre of the nested marker relative to the target centre", length=3)
    nested_weights: tuple = P((), "-", "centroid weights of the nested marker's 4 corners (empty: the big marker's lateral Q matched where the switch starts)")
    switch_angle_deg: float = P(30.0, "deg", "a point of points_m this far off the optical axis starts the switch to the nested marker", 1.0, 89.0)
    switch_blend_s: float = P(1.0, "s", "length of the feature blend from the big marker to the nested one (0: at once)", 0.0, 30.0)

    def __post_init__(self):
        if not self.nested_size_m > 0.0:
            if self.nested_weights:
                raise ConfigError("target.nested_weights: no nested marker (target.nested_size_m = 0)")
            return
        w = self.nested_weights
        if w and (len(w) != 4 or any(isinstance(x, tuple) or x < 0.0 for x in w) or not sum(w) > 0.0):
            raise ConfigError(f"target.nested_weights: 4 weights >= 0, not all zero (one per nested corner), got {list(w)!r}")
        zs = [p[2] for p in self.points_m]
        if zs and max(zs) - min(zs) < 1e-9 and abs(self.nested_centre_m[2] - zs[0]) > 1e-9:
            # the image predicts the unseen marker from the seen one through the pad plane
            raise ConfigError(f"target.nested_centre_m: the nested marker must lie in the target plane "
                              f"(down = {zs[0]:g} m), got {self.nested_centre_m[2]:g}")
        n, e, _ = self.nested_centre_m
        reach = (self.nested_size_m + self.marker_size_m) / 2.0
        for i, p in enumerate(self.points_m):
            if abs(p[0] - n) < reach and abs(p[1] - e) < reach:
                raise ConfigError(f"target.nested_size_m: the nested marker ({self.nested_size_m:g} m at "
                                  f"{n:g}, {e:g}) overlaps the {self.marker_size_m:g} m marker at target point {i}")

    @property
    def nested_points_m(self) -> tuple:
        """The nested marker's corners (OpenCV order: (N+,E-), (N+,E+), (N-,E+), (N-,E-)) about
        the target centre, m, NED; () without a nested marker."""
        if not self.nested_size_m > 0.0:
            return ()
        h = self.nested_size_m / 2.0
        n, e, d = self.nested_centre_m
        return tuple((n + sn * h, e + se * h, d) for sn, se in ((1, -1), (1, 1), (-1, 1), (-1, -1)))


@dataclass(frozen=True)
class Desired:
    position_m: tuple = P((0.0, 0.0, -2.0), "m, NED", "desired camera position relative to the target centre", length=3)


@dataclass(frozen=True)
class Gains:
    k1: float = P(1.0, "N s/m", "backstepping gain k1 (position error)", 1e-3, 1e3)
    k2: float = P(2.5, "1/m", "backstepping gain k2 (velocity), Theorem 1: k2 > lam_max", 1e-3, 1e4)
    k3: float = P(16.0, "-", "backstepping gain k3 (force)", 1e-3, 1e5)
    k4: float = P(20.0, "-", "backstepping gain k4 (force rate)", 1e-3, 1e5)
    k_yaw: float = P(1.0, "1/s", "yaw-rate damping: w3 = -k_yaw * yawspeed", 0.0, 100.0)
    feature: str = P("centroid", "-", "centroid (the paper) or conditioned (depth-weighted, offboard/control/DERIVATION.md section 7)",
                     choices=("centroid", "conditioned"))
    depth_gain: float = P(1.0, "-", "conditioned feature: gain on the NED down component of delta1", 1.0, 100.0)
    depth_min_m: float = P(1.9, "m", "smallest range to the target points (bounds lam_max)", 0.05, 1e3)
    depth_max_m: float = P(2.5, "m", "largest range to the target points (bounds lam_min)", 0.05, 1e3)
    view_cone_deg: float = P(15.0, "deg", "largest angle of the camera off the target's vertical (Q bounds)", 0.0, 80.0)


@dataclass(frozen=True)
class Limits:
    max_rate_rad_s: float = P(2.0, "rad/s", "roll/pitch rate setpoint limit", 0.05, 20.0)
    max_yaw_rate_rad_s: float = P(1.0, "rad/s", "yaw rate setpoint limit", 0.0, 20.0)
    thrust_min_norm: float = P(0.08, "0..1", "lowest normalised thrust sent", 0.0, 1.0)
    thrust_max_norm: float = P(0.9, "0..1", "highest normalised thrust sent", 0.0, 1.0)
    max_tilt_deg: float = P(35.0, "deg", "tilt beyond which rates that tilt further are cut", 1.0, 89.0)
    tilt_time_s: float = P(0.1, "s", "approach to the tilt limit: tilting speed <= (max - tilt) / this (0: hard cut)", 0.0, 5.0)
    view_time_s: float = P(0.1, "s", "approach to the edge of the camera's view: a target point nears it at <= (room left) / this (0: hard cut)", 0.0, 5.0)
    max_thrust_rate_n_s: float = P(50.0, "N/s", "limit on the dynamic-extension udot", 0.01, 1e4)


@dataclass(frozen=True)
class Control:
    rate_hz: float = P(100.0, "Hz", "setpoint rate", 1.0, 1000.0)
    rate_mapping: str = P("lead", "-", "lead: Omega_sp = Omega + lead_s w; integrate: Omega_sp += w dt",
                          choices=("lead", "integrate"))
    lead_s: float = P(0.05, "s", "lead time of the lead mapping (about the inner loop's time constant)", 0.0, 2.0)
    inner_t50_s: float = P(0.0347, "s", "measured rate-step response of the autopilot: time to 50% (time-scale check)", 1e-4, 5.0)
    inner_t90_s: float = P(0.1151, "s", "... and time to 90% (defaults: a 50 ms first-order loop)", 1e-4, 5.0)
    inner_freq_hz: tuple = P((), "Hz", "measured rate-loop frequency response: frequencies, ascending (empty: model the loop from t50/t90)")
    inner_gain: tuple = P((), "-", "... gain |rate measured / rate setpoint sent| at each frequency")
    inner_phase_deg: tuple = P((), "deg", "... phase at each frequency (negative = lag; what a client sees over the link)")
    min_phase_margin_deg: float = P(45.0, "deg", "gain check: phase margin the lateral loops must keep through the inner loop", 0.0, 90.0)
    min_modulus_margin: float = P(0.5, "-", "gain check: smallest |1 + L| allowed (distance of the Nyquist curve from -1)", 0.0, 1.0)
    rate_filter_hz: float = P(0.0, "Hz", "first-order low-pass on measured body rates before the law (0: off)", 0.0, 500.0)
    max_dt_s: float = P(0.1, "s", "longest step the controller integrates over (longer gaps are clipped)", 1e-4, 1.0)
    engage_blend_s: float = P(3.0, "s", "bumpless engagement: the goal centroid blends from the measured one to the goal over this (DERIVATION.md section 9; 0: off)", 0.0, 60.0)


@dataclass(frozen=True)
class Estimator:
    imu: bool = P(True, "-", "estimate hover throttle and thrust slope from the accelerometer")
    adaptive: bool = P(True, "-", "adaptive-backstepping hover correction from the servo errors")
    gamma: float = P(2.0, "N^2/s", "adaptive gain (offboard/control/ESTIMATOR.md)", 0.0, 100.0)
    motor_tau_s: float = P(0.03, "s", "lag from throttle sent to thrust, for the IMU estimator", 0.0, 1.0)
    accel_noise_m_s2: float = P(5.0, "m/s^2", "accelerometer noise the IMU estimator assumes (1 sigma)", 1e-4, 50.0)
    slope_m_s2: float = P(0.0, "m/s^2", "seed of the thrust slope per unit throttle (0: g / hover)", 0.0, 200.0)
    disturbance: bool = P(True, "-", "integral action: estimate a constant NED force disturbance from the servo errors (ESTIMATOR.md section 3)")
    disturbance_rate: float = P(0.12, "N^2/s", "adaptation gain gamma of the disturbance estimate (check-gains bounds it)", 0.0, 100.0)
    velocity: str = P("vision", "-", "velocity the law uses: autopilot (LOCAL_POSITION_NED), vision (bearings + IMU) or fused (+ the autopilot's, with a bias state)",
                      choices=("autopilot", "vision", "fused"))
    vision_noise_m: float = P(0.01, "m", "noise of the position fix from the bearings (1 sigma), for the velocity filter", 1e-4, 10.0)
    autopilot_vel_noise_m_s: float = P(0.1, "m/s", "noise of the autopilot's velocity as the fused filter's measurement (1 sigma)", 1e-4, 10.0)
    disturbance_max_n: float = P(3.0, "N", "radius of the ball the disturbance estimate is projected onto", 0.0, 1000.0)


@dataclass(frozen=True)
class Camera:
    mount_rpy_deg: tuple = P((0.0, 0.0, 0.0), "deg", "camera->body rotation (roll, pitch, yaw); zero = optical axis along body +z (down)", length=3)
    fov_deg: float = P(150.0, "deg", "full field of view (cone) of the camera (wide-angle lens)", 1.0, 360.0)
    noise_rad: float = P(0.0, "rad", "simulated bearing noise (1 sigma)", 0.0, 0.5)


@dataclass(frozen=True)
class Safety:
    target_timeout_s: float = P(0.5, "s", "target not seen for this long -> hold", 0.01, 60.0)
    telemetry_timeout_s: float = P(0.3, "s", "telemetry older than this -> hold", 0.01, 60.0)
    link_timeout_s: float = P(1.5, "s", "no MAVLink traffic for this long -> stop sending; the autopilot's failsafe takes over", 0.05, 60.0)


@dataclass(frozen=True)
class Land:
    settle_tol_m: float = P(0.05, "m", "--land: the descent begins once the servo's own estimate of the camera position is within this of the desired one ...", 0.005, 1.0)
    settle_s: float = P(2.0, "s", "... for this long (the vision filter's position, else the bearings' fix)", 0.0, 60.0)
    descent_gain_1_s: float = P(0.5, "1/s", "descent speed v = clamp(k (h - rest_height_m), min_speed, max_speed) at height h (corners rounded)", 0.01, 10.0)
    min_speed_m_s: float = P(0.2, "m/s", "slowest descent speed: the last segment, near the pad", 0.02, 1.0)
    max_speed_m_s: float = P(0.5, "m/s", "fastest descent speed", 0.02, 3.0)
    ramp_s: float = P(1.0, "s", "the descent speed blends in from zero over this", 0.0, 10.0)
    end_height_m: float = P(-0.5, "m", "the profile goes on below the pad surface at min_speed until touchdown, at most down to this: the goal presses the vehicle onto the pad", -5.0, 0.0)
    rest_height_m: float = P(0.0, "m", "height of the camera above the pad when the vehicle rests on it (landing gear)", 0.0, 2.0)
    lost_height_m: float = P(1.0, "m", "target lost below this height: lost_action; above it the servo's target-lost failsafe (level hold, hand back)", 0.0, 50.0)
    lost_action: str = P("continue", "-", "target lost low: continue (descend on the estimate) or climb (climb on the estimate back to the start height to re-acquire)",
                         choices=("continue", "climb"))
    touchdown: str = P("own", "-", "own: detect the touchdown, cut the thrust, disarm; autopilot: hand over to the autopilot's LAND at handover_height_m",
                       choices=("own", "autopilot"))
    handover_height_m: float = P(0.3, "m", "touchdown = autopilot: switch to its LAND when the estimated height is below this", 0.0, 10.0)
    contact_vz_m_s: float = P(0.25, "m/s", "own touchdown detector: |vertical speed| at most this (PX4 LNDMC_Z_VEL_MAX)", 0.01, 2.0)
    trigger_s: float = P(1.0, "s", "own touchdown detector: ground contact, maybe landed, landed need a third of this each (PX4 LNDMC_TRIG_TIME)", 0.1, 10.0)
    disarm_timeout_s: float = P(10.0, "s", "after touchdown, how long to ask for the disarm (MAV_CMD_COMPONENT_ARM_DISARM 0) before giving up", 0.5, 120.0)
    off_pad_limit_m: float = P(0.1, "m", "a touchdown farther than this from the pad centre (horizontal, by truth) is reported landed:off-pad", 0.0, 10.0)


SECTIONS: dict[str, type] = {
    "vehicle": Vehicle, "target": Target, "desired": Desired, "gains": Gains,
    "limits": Limits, "control": Control, "estimator": Estimator, "camera": Camera, "safety": Safety,
    "land": Land,
}


@dataclass(frozen=True)
class Config:
    vehicle: Vehicle = field(default_factory=Vehicle)
    target: Target = field(default_factory=Target)
    desired: Desired = field(default_factory=Desired)
    gains: Gains = field(default_factory=Gains)
    limits: Limits = field(default_factory=Limits)
    control: Control = field(default_factory=Control)
    estimator: Estimator = field(default_factory=Estimator)
    camera: Camera = field(default_factory=Camera)
    safety: Safety = field(default_factory=Safety)
    land: Land = field(default_factory=Land)

    @property
    def weights(self) -> tuple[float, ...]:
        w = self.target.weights
        return tuple(float(x) for x in w) if w else (1.0,) * len(self.target.points_m)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain dict (lists for tuples), the inverse of config_from_dict."""
        def plain(v):
            return [plain(x) for x in v] if isinstance(v, tuple) else v
        return {name: {f.name: plain(getattr(getattr(self, name), f.name)) for f in fields(cls)}
                for name, cls in SECTIONS.items()}

    def replace(self, **sections: dict[str, Any]) -> "Config":
        """A copy with some keys changed, validated: cfg.replace(gains={"k1": 2.0})."""
        from offboard.config.validation import config_from_dict

        d = self.to_dict()
        for sec, vals in sections.items():
            if sec not in d:
                raise ConfigError(f"unknown section [{sec}]")
            d[sec].update(vals)
        return config_from_dict(d)

    # --- the core's typed parameters ----------------------------------------------------
    def law_params(self) -> LawParams:
        g = self.gains
        return LawParams(self.vehicle.mass_kg, g.k1, g.k2, g.k3, g.k4, g.k_yaw, g.feature, g.depth_gain)

    def target_params(self) -> TargetParams:
        r, p, y = (math.radians(a) for a in self.camera.mount_rpy_deg)
        R_bc = quat_to_rot(euler_to_quat(r, p, y))
        axis = (R_bc[2], R_bc[5], R_bc[8])  # camera +z in the body frame = NED when level, yaw 0
        t = self.target
        outer = tuple(tuple(p) for p in t.points_m)
        if not t.nested_points_m:
            return TargetParams(outer, self.weights, tuple(self.desired.position_m), axis,
                                self.camera.fov_deg)  # type: ignore[arg-type]
        inner = t.nested_points_m
        n, k = len(outer), len(inner)
        alpha_in = tuple(float(x) for x in t.nested_weights) if t.nested_weights else \
            matched_inner_weights(outer, self.weights, inner, t.switch_angle_deg, axis)
        nested = NestedParams(tuple(range(n)), tuple(range(n, n + k)), self.weights, alpha_in,
                              t.switch_angle_deg, t.switch_blend_s)
        # before the switch the feature is the big marker's alone: the nested corners weigh 0
        return TargetParams(outer + inner, self.weights + (0.0,) * k, tuple(self.desired.position_m), axis,
                            self.camera.fov_deg, nested)  # type: ignore[arg-type]

    def mapping_params(self) -> MappingParams:
        c = self.control
        return MappingParams(c.rate_mapping, c.lead_s, c.rate_filter_hz, c.max_dt_s, c.engage_blend_s)

    def limit_params(self) -> LimitParams:
        lim = self.limits
        return LimitParams(lim.max_rate_rad_s, lim.max_yaw_rate_rad_s, lim.thrust_min_norm, lim.thrust_max_norm,
                           lim.max_tilt_deg, lim.tilt_time_s, lim.max_thrust_rate_n_s, lim.view_time_s)

    def disturbance_params(self) -> DisturbanceParams:
        e = self.estimator
        return DisturbanceParams(e.disturbance, e.disturbance_rate, e.disturbance_max_n)

    def controller_params(self) -> ControllerParams:
        """What offboard.control.controller.Controller takes."""
        e = self.estimator
        est = EstimatorParams(imu=e.imu, adaptive=e.adaptive, gamma=e.gamma, motor_tau_s=e.motor_tau_s,
                              accel_noise_m_s2=e.accel_noise_m_s2)
        return ControllerParams(self.law_params(), self.target_params(), self.limit_params(),
                                self.mapping_params(), est, self.vehicle.hover_thrust_norm,
                                e.slope_m_s2 or None, self.disturbance_params(),
                                RelativeParams(e.velocity, e.vision_noise_m, autopilot_noise_m_s=e.autopilot_vel_noise_m_s))

    def gain_check_params(self) -> GainCheckParams:
        """What offboard.control.gains.check_gains takes."""
        g, c = self.gains, self.control
        return GainCheckParams(self.law_params(), self.target_params(), g.depth_min_m, g.depth_max_m,
                               g.view_cone_deg,
                               InnerLoopResponse(c.inner_t50_s, c.inner_t90_s, c.inner_freq_hz, c.inner_gain,
                                                 c.inner_phase_deg),
                               c.rate_hz, self.mapping_params(), c.min_phase_margin_deg, c.min_modulus_margin,
                               self.disturbance_params())

    def baseline_params(self) -> BaselineParams:
        """What offboard.baselines.factory.make_baseline takes."""
        g = self.gains
        return BaselineParams(tuple(tuple(p) for p in self.target.points_m), tuple(self.desired.position_m),
                              g.depth_min_m, g.depth_max_m)  # type: ignore[arg-type]
