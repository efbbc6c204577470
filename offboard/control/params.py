"""Typed parameters of the pure core: what the controller and the gain checker need, nothing more.

The configuration layer (offboard/config/) validates the user's TOML and builds these with
`Config.controller_params()` and `Config.gain_check_params()`; the core never reads a config
file or imports the configuration package. Frames and units are in the field names: NED for
positions, FRD for body quantities, SI units throughout, thrust normalised to 0..1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from offboard.control.disturbance import DisturbanceParams
from offboard.control.estimator import EstimatorParams
from offboard.control.nested import NestedParams
from offboard.control.relative import RelativeParams
from offboard.types import Vec3


@dataclass(frozen=True, slots=True)
class LawParams:
    """Gains of the backstepping law (DERIVATION.md section 4) and the yaw damping.

    mass_kg: the law's m. k1 (N s/m), k2 (1/m), k3, k4 (-): the four gains, all > 0.
    k_yaw_1_s: yaw-rate damping, w3 = -k_yaw * yawspeed. feature: "centroid" (the paper) or
    "conditioned" (delta1 scaled by diag(1, 1, depth_gain) in NED, DERIVATION.md section 7).
    """

    mass_kg: float
    k1: float
    k2: float
    k3: float
    k4: float
    k_yaw_1_s: float = 1.0
    feature: str = "centroid"
    depth_gain: float = 1.0


@dataclass(frozen=True, slots=True)
class TargetParams:
    """The target points (m, NED, about the target centre), their centroid weights alpha_i
    (one per point, resolved: never empty) and the desired camera position (m, NED, about the
    target centre); for the geometry checks, the camera's optical axis (unit, NED) with the
    vehicle level at yaw 0, and its full field of view (deg). nested: a small marker's points
    among them and the feature switch to them (nested.py; None: one point set)."""

    points_ned_m: tuple[Vec3, ...]
    weights: tuple[float, ...]
    desired_pos_ned_m: Vec3
    optical_axis_ned: Vec3 = (0.0, 0.0, 1.0)
    fov_deg: float = 360.0
    nested: NestedParams | None = None


@dataclass(frozen=True, slots=True)
class LimitParams:
    """The command envelope. Field names match offboard.safety.envelope's `limits` argument."""

    max_rate_rad_s: float = 2.0
    max_yaw_rate_rad_s: float = 1.0
    thrust_min_norm: float = 0.08
    thrust_max_norm: float = 0.9
    max_tilt_deg: float = 35.0
    tilt_time_s: float = 0.1
    max_thrust_rate_n_s: float = 50.0
    view_time_s: float = 0.1      # approach to the edge of the camera's view (view.py)


@dataclass(frozen=True, slots=True)
class MappingParams:
    """From the law's angular accelerations to rate setpoints (DERIVATION.md section 6).

    rate_mapping: "lead" (Omega_sp = Omega + lead_s w) or "integrate" (Omega_sp += w dt).
    rate_filter_hz: first-order low-pass on the measured rates before the law (0: off).
    max_dt_s: longest step integrated over; longer gaps are clipped.
    engage_blend_s: at engagement the goal centroid starts at the measured one and moves to the
    goal along a smooth blend of this length (DERIVATION.md section 9; 0: the goal at once).
    """

    rate_mapping: str = "lead"
    lead_s: float = 0.05
    rate_filter_hz: float = 0.0
    max_dt_s: float = 0.1
    engage_blend_s: float = 0.0


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Everything offboard.control.controller.Controller needs.

    hover_thrust_norm: fallback hover throttle (0..1) when the autopilot reports none.
    slope_seed_m_s2: seed of the thrust slope per unit throttle (None: g / hover).
    """

    law: LawParams
    target: TargetParams
    limits: LimitParams = field(default_factory=LimitParams)
    mapping: MappingParams = field(default_factory=MappingParams)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    hover_thrust_norm: float = 0.5
    slope_seed_m_s2: float | None = None
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    relative: RelativeParams = field(default_factory=RelativeParams)


@dataclass(frozen=True, slots=True)
class InnerLoopResponse:
    """The autopilot's measured rate loop, as the controller sees it over the link.

    t50_s, t90_s: rate-step response, time to 50 % and 90 % (s).
    freq_hz, gain, phase_deg: measured frequency response, rate setpoint sent -> rate measured
    (sine fits over the link; phase in degrees, negative = lag), ascending frequencies. Empty:
    the gain checker models the loop as the first order plus dead time of the step figures.
    """

    t50_s: float
    t90_s: float
    freq_hz: tuple[float, ...] = ()
    gain: tuple[float, ...] = ()
    phase_deg: tuple[float, ...] = ()


@dataclass(frozen=True, slots=True)
class GainCheckParams:
    """Everything offboard.control.gains.check_gains needs.

    depth_min_m / depth_max_m: range bounds of the target points (bound Q's eigenvalues);
    view_cone_deg: largest angle of the camera off the target's vertical; rate_hz: the
    setpoint rate; min_phase_margin_deg / min_modulus_margin: what the lateral loops must keep
    through the inner loop (DERIVATION.md section 8).
    """

    law: LawParams
    target: TargetParams
    depth_min_m: float
    depth_max_m: float
    view_cone_deg: float
    inner: InnerLoopResponse
    rate_hz: float
    mapping: MappingParams = field(default_factory=MappingParams)
    min_phase_margin_deg: float = 45.0
    min_modulus_margin: float = 0.5
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
