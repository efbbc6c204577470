"""The autopilot's estimate error: how its EKF's position, velocity and heading differ from truth.

Telemetry (sitl.messages) and the autopilot's own position cascade (sitl.position_control)
read the estimate as truth + this error; the ground-truth messages never carry it. Three modes
(`SimOptions.estimate_errors`):

- "none": the estimate is the truth.
- "position": a position error only, an Ornstein-Uhlenbeck process per axis with the flavour's
  `pos_wander_std_m` / `pos_wander_tau_s` (VehicleParams); velocity and heading exact.
- "recorded": the error process fitted to the real SITLs' truth-vs-estimate recordings
  (docs/estimate-errors.md has the figures and the command that regenerates them):

    velocity error   e_v' = -e_v / tau_v + noise, per NED axis (Gauss-Markov), stationary std
                     sigma_i (1 + |e_psi| / psi_ref): a filter whose heading is wrong projects
                     its accelerometer wrongly and wanders further (the recordings with the
                     larger heading error have the larger velocity error);
    position error   e_p' = e_v - e_p / tau_p: the velocity error's integral, pulled back by the
                     position fix (GNSS) with time constant tau_p (the recorded position error is
                     close to tau_p times the velocity error, in every recording);
    heading error    e_psi' = b - e_psi / tau_psi + noise (a slow Gauss-Markov wander), and
                     b' = -b / tau_b + s k(t) max(0, |w_xy| - w_0): a filter without a heading
                     reference (PX4 SIH: "no heading reference") that is shaken early after
                     boot (roll/pitch rate |w_xy| above w_0) takes a heading-rate error b
                     that it integrates for tens of seconds, then forgets (tau_psi); the gain
                     k(t) = k_0 exp(-t_boot / T_align) shrinks as the filter aligns; s = +-1
                     is drawn once per vehicle from the seed.

  It is the simplest process that reproduces the recorded statistics (median and p90 of the
  horizontal velocity and position error, the heading error, the velocity error's time scale):
  a first-order velocity error alone makes the position error unbounded or, with an independent
  position process, uncorrelated with it, which the recordings are not; a heading error without
  the excitation would not grow after the engagement transient as the from-boot flight's did.

The flavour's attitude loop tracks setpoints in the true frame: the heading error is in what it
reports (attitude, heading), which is exact for body-rate setpoints (PX4 offboard rates) and a
small approximation for ArduPilot's attitude setpoints (its recorded heading error is small).
Frames: NED; units m, m/s, rad; runs at the autopilot's tick. Never raises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

MODES = ("none", "position", "recorded")


@dataclass(frozen=True, slots=True)
class RecordedErrorModel:
    """Parameters of the "recorded" process (see the module docstring; SI units, rad)."""

    vel_std_m_s: tuple[float, float, float]     # sigma per NED axis at zero heading error
    vel_tau_s: float                            # tau_v
    pos_tau_s: float                            # tau_p
    heading_ref_rad: float                      # psi_ref (inf: no coupling)
    heading_std_rad: float                      # the heading's own Gauss-Markov wander
    heading_tau_s: float                        # tau_psi
    kick_gain_1_s: float = 0.0                  # k_0: heading-rate error (rad/s) per rad of excess tilt rate
    kick_rate_rad_s: float = 0.5                # w_0
    kick_rate_tau_s: float = 15.0               # tau_b
    align_s: float = 45.0                       # T_align


# PX4 1.18 SIH (airframe 10040): px4-1.18-sih-*.tlog in the shared real-SITL logs
PX4_RECORDED = RecordedErrorModel(
    vel_std_m_s=(0.075, 0.21, 0.09), vel_tau_s=5.5, pos_tau_s=0.7, heading_ref_rad=math.radians(12.0),
    heading_std_rad=math.radians(1.0), heading_tau_s=60.0, kick_gain_1_s=0.125, kick_rate_rad_s=0.5,
    kick_rate_tau_s=15.0, align_s=55.0)
# ArduCopter 4.7-dev SITL: arducopter-4.7dev-*.tlog; no excitation-driven heading error
ARDUPILOT_RECORDED = RecordedErrorModel(
    vel_std_m_s=(0.016, 0.016, 0.004), vel_tau_s=8.0, pos_tau_s=0.9, heading_ref_rad=math.inf,
    heading_std_rad=math.radians(1.5), heading_tau_s=30.0)
RECORDED = {"px4": PX4_RECORDED, "ardupilot": ARDUPILOT_RECORDED}


def check_mode(mode: str) -> str:
    """The mode, or ValueError naming the choices."""
    if mode not in MODES:
        raise ValueError(f"estimate_errors must be one of {', '.join(MODES)}, got {mode!r}")
    return mode


class EstimateError:
    """The estimate error of one autopilot: `pos_ned_m` (m), `vel_ned_m_s` (m/s), `heading_rad`
    (estimate minus truth, ZYX yaw). `active` says whether velocity or heading can differ from
    truth (telemetry then adds them; otherwise it reports the body's own numbers untouched)."""

    def __init__(self, mode: str, flavour: str, vehicle: Any, rng: Any):
        self.mode = check_mode(mode)
        self.v = vehicle
        self.rng = rng
        self.pos_ned_m = [0.0, 0.0, 0.0]
        self.vel_ned_m_s = [0.0, 0.0, 0.0]
        self.heading_rad = 0.0
        self.heading_rate_rad_s = 0.0
        self.model = RECORDED.get(flavour) if mode == "recorded" else None
        self.active = self.model is not None
        self._sign = (1.0 if rng.random() < 0.5 else -1.0) if self.active else 1.0

    def step(self, dt: float, t_boot_s: float) -> None:
        """Advance the error by dt (s) at t_boot_s (sim s since boot)."""
        if self.mode == "position":
            self._step_position(dt)
        elif self.model is not None and dt > 0.0:
            self._step_recorded(dt, t_boot_s, self.model)

    def _step_position(self, dt: float) -> None:
        """Ornstein-Uhlenbeck position error with the vehicle's pos_wander_std_m / _tau_s."""
        sh, sv = self.v.p.pos_wander_std_m
        if sh <= 0.0 and sv <= 0.0:
            return
        a = dt / self.v.p.pos_wander_tau_s
        k = math.sqrt(2.0 * a)
        w = self.pos_ned_m
        g = self.rng.gauss
        w[0] += -a * w[0] + sh * k * g(0.0, 1.0)
        w[1] += -a * w[1] + sh * k * g(0.0, 1.0)
        w[2] += -a * w[2] + sv * k * g(0.0, 1.0)

    def _step_recorded(self, dt: float, t_boot_s: float, m: RecordedErrorModel) -> None:
        g = self.rng.gauss
        # heading: the excitation-driven heading-rate error, then its own slow wander
        x = self.v.body.x
        excess = math.hypot(x[10], x[11]) - m.kick_rate_rad_s
        kick = m.kick_gain_1_s * math.exp(-t_boot_s / m.align_s) * excess if excess > 0.0 else 0.0
        if not math.isfinite(kick):
            kick = 0.0
        self.heading_rate_rad_s += dt * (self._sign * kick - self.heading_rate_rad_s / m.kick_rate_tau_s)
        a_h = dt / m.heading_tau_s
        self.heading_rad += dt * self.heading_rate_rad_s - a_h * self.heading_rad \
            + m.heading_std_rad * math.sqrt(2.0 * a_h) * g(0.0, 1.0)
        self.heading_rad = math.remainder(self.heading_rad, 2.0 * math.pi)
        # velocity: Gauss-Markov per axis, wider with the heading error; position: its leaky integral
        scale = 1.0 + abs(self.heading_rad) / m.heading_ref_rad
        a_v = dt / m.vel_tau_s
        k_v = math.sqrt(2.0 * a_v) * scale
        ev, ep = self.vel_ned_m_s, self.pos_ned_m
        for i in range(3):
            ev[i] += -a_v * ev[i] + m.vel_std_m_s[i] * k_v * g(0.0, 1.0)
            ep[i] += dt * (ev[i] - ep[i] / m.pos_tau_s)

    # --- what the estimate says ------------------------------------------------------------
    def vel(self, x: Any) -> tuple[float, float, float]:
        """The estimated velocity (m/s, NED) of body state x."""
        if not self.active:
            return (x[3], x[4], x[5])
        e = self.vel_ned_m_s
        return (x[3] + e[0], x[4] + e[1], x[5] + e[2])

    def q(self, x: Any) -> tuple[float, float, float, float]:
        """The estimated attitude (w, x, y, z, body FRD -> NED) of body state x: the true one
        turned about down by the heading error."""
        if not self.active or self.heading_rad == 0.0:
            return (x[6], x[7], x[8], x[9])
        c, s = math.cos(0.5 * self.heading_rad), math.sin(0.5 * self.heading_rad)
        w, qx, qy, qz = x[6], x[7], x[8], x[9]
        # (c, 0, 0, s) * q
        return (c * w - s * qz, c * qx - s * qy, c * qy + s * qx, c * qz + s * w)
