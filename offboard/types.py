"""Frozen value types that cross module boundaries.

Frames and units: NED world, FRD body, SI, radians. Vectors are plain float tuples (for
3-vectors, plain Python floats cost far less than numpy's per-call overhead: tools/bench.py
compares the two); rotations are 9-tuples, row-major.
"""

from __future__ import annotations

from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Mat3 = tuple[float, float, float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class Observation:
    """One timestamped sample of what the controller may use.

    t_s: sample time on the vehicle's clock (s). q_wxyz: attitude, body FRD -> NED.
    rate_frd_rad_s: body rates. vel_ned_m_s: velocity in NED.
    bearings_frd: unit bearings of the target points in the body frame, in the order of the
    configured target points; None when the target is not seen.
    pos_ned_m: the autopilot's position estimate (logging, virtual camera), optional.
    accel_frd_m_s2: specific force from the IMU (for thrust estimation), optional.
    t_host_s: when the sample arrived, on the driving clock (the runtime's one clock: sim time
    in lockstep, time.monotonic() in real time); None where there is no host (a log's own).
    bearings_capture: (t_capture_s on the vehicle's clock, unit bearings in NED at that time,
    in target-point order, None for a point not seen) of the camera frame bearings_frd came
    from, where the camera has a latency; None: bearings_frd are of t_s.
    """

    t_s: float
    q_wxyz: Quat
    rate_frd_rad_s: Vec3
    vel_ned_m_s: Vec3
    bearings_frd: tuple[Vec3, ...] | None = None
    pos_ned_m: Vec3 | None = None
    accel_frd_m_s2: Vec3 | None = None
    t_host_s: float | None = None
    bearings_capture: tuple[float, tuple[Vec3 | None, ...]] | None = None


@dataclass(frozen=True, slots=True)
class TruthSample:
    """The simulator's ground truth (PX4 SITL HIL_STATE_QUATERNION, ArduPilot SITL SIM_STATE),
    in the autopilot's local NED frame (lat/lon/alt converted about the local origin).

    t_s: vehicle time it refers to (s; the time of the estimate it was paired with when the
    message carries none); t_host_s: arrival on the driving clock. q_wxyz: body FRD -> NED.
    """

    t_s: float
    t_host_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: Quat


@dataclass(frozen=True, slots=True)
class Command:
    """A setpoint as autopilots accept it: body rates (rad/s, FRD) and normalised thrust 0..1."""

    t_s: float
    rate_frd_rad_s: Vec3
    thrust_norm: float


# Saturation flags in ControllerStatus.saturation (bitmask).
SAT_RATE = 1
SAT_THRUST_LOW = 2
SAT_THRUST_HIGH = 4
SAT_TILT = 8
SAT_THRUST_RATE = 16


@dataclass(frozen=True, slots=True)
class ControllerStatus:
    """What the law computed on one step (for logs, plots and replay).

    delta1..delta4: backstepping errors (body frame, dimensionless / scaled). L: storage
    function. u_n, udot_n_s: dynamic-extension thrust state (N, N/s). w_rad_s2: commanded
    angular acceleration (w1, w2, w3). v_n_s2: commanded second derivative of thrust.
    hover_thrust_norm / thrust_gain_n_per_norm (N per unit throttle): the thrust model in use (estimated online when
    the estimator is on); extra['hover_sigma'] (1-sigma of the IMU estimate: its convergence),
    extra['hover_adapt'] (the adaptive correction) and extra['hover_bounds'] (the projection).
    saturation: SAT_* bitmask of limits hit on this step.
    """

    t_s: float
    delta1: Vec3
    delta2: Vec3
    delta3: Vec3
    delta4: Vec3
    L: float
    u_n: float
    udot_n_s: float
    w_rad_s2: Vec3
    v_n_s2: float
    hover_thrust_norm: float
    thrust_gain_n_per_norm: float
    saturation: int = 0
    extra: dict = field(default_factory=dict)
