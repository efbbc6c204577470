"""Thrust models: normalised throttle <-> thrust (N), around the hover point.

thrust_norm = hover + (u/m - g) / gain, gain in m/s^2 per unit throttle. With gain = g/hover
this is the linear-through-zero model of DERIVATION.md (thrust = hover * u / (m g)); real
autopilots have a flatter curve near hover (sysid: PX4 ~11 vs 20.6, ArduCopter ~24 vs 26.9).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ThrustModel:
    """Affine model around hover. gain_m_s2 = None means linear through zero."""

    hover_norm: float
    mass_kg: float
    gravity_m_s2: float = 9.80665
    gain_m_s2: float | None = None

    @property
    def slope_m_s2(self) -> float:
        """Acceleration per unit throttle (m/s^2)."""
        return self.gain_m_s2 if self.gain_m_s2 is not None else self.gravity_m_s2 / self.hover_norm

    def norm_from_thrust(self, thrust_n: float) -> float:
        return self.hover_norm + (thrust_n / self.mass_kg - self.gravity_m_s2) / self.slope_m_s2

    def thrust_from_norm(self, thrust_norm: float) -> float:
        return self.mass_kg * (self.gravity_m_s2 + (thrust_norm - self.hover_norm) * self.slope_m_s2)
