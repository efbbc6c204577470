"""Stability margins of the lateral servo loop through the autopilot's measured rate loop.

DERIVATION.md section 8. Linearised about hover at the goal, each lateral axis of the law is a
state feedback w = W(s) Omega on the measured body rate Omega, its integrals (tilt, velocity,
position) reached through the rigid body (tilt' = Omega, v' = -g tilt, x' = v):

    W(s) = -b - K c3 / s - K / (k1 s^2) - K q / (m s^3),   K = (a + b) / c4,

with a = k1 k2 / m, b = (k1 k2 + k3 + k4) / m, c3, c4 as in the law and q the eigenvalue of Q
along that axis. The mapping turns w into the rate setpoint (lead: Omega_sp = Omega + lead_s w,
so H = 1 + lead_s W; integrate: Omega_sp = int w dt, so H = W / s) and the autopilot returns
Omega = G(j 2 pi f) Omega_sp, G measured (sine sweeps: what a client sees over MAVLink). The
loop broken at the setpoint is L = -G H; the closed loop has 1 + L = 0.

Reported: the phase margin at every gain crossover |L| = 1 (the smallest), the modulus
margin min |1 + L| (the distance of the Nyquist curve from -1: bounds the gain margin by
1 / (1 - mm) and the phase margin by 2 asin(mm / 2) at once) and |L| at the highest frequency
measured (a loop still above 1 there cannot be certified from the table).
Pure: numpy only, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.control.params import InnerLoopResponse, LawParams

GRAVITY_M_S2 = 9.80665
TABLE_RATE_HZ = 100.0   # the sweeps were flown with setpoints at this rate


@dataclass(frozen=True)
class LoopMargins:
    """Margins of L = -G H over the frequencies checked (Hz, deg, -)."""

    phase_margin_deg: float        # smallest over the crossovers; +inf when |L| never reaches 1
    crossover_hz: float | None     # where the smallest phase margin is
    modulus_margin: float          # min over f of |1 + L|
    modulus_hz: float
    top_gain: float                # |L| at the highest frequency checked
    top_hz: float
    q: float                       # the Q eigenvalue (1/m) these are for


def fopdt_from_step(t50_s: float, t90_s: float) -> tuple[float, float]:
    """First order plus dead time (tau, delay) with the given times to 50% and 90%:
    t = delay + tau ln(1 / (1 - fraction)). A delay that would come out negative is zero."""
    tau = (t90_s - t50_s) / (math.log(10.0) - math.log(2.0))
    delay = t50_s - tau * math.log(2.0)
    if delay < 0.0:
        tau, delay = t50_s / math.log(2.0), 0.0
    return tau, delay


def inner_response(inner: InnerLoopResponse, f_hz: np.ndarray, rate_hz: float = TABLE_RATE_HZ) -> np.ndarray:
    """G(j 2 pi f): the measured table when there is one (gain interpolated linearly, phase
    through the interpolated delay -phase / (360 f), both held beyond the table's ends), else
    the first order plus dead time of the step figures. A control rate below the table's adds
    half its extra period of delay (zero-order hold)."""
    f = np.asarray(f_hz, dtype=float)
    extra_s = max(0.0, 0.5 * (1.0 / rate_hz - 1.0 / TABLE_RATE_HZ))
    if inner.freq_hz:
        F = np.asarray(inner.freq_hz, dtype=float)
        gain = np.interp(f, F, np.asarray(inner.gain, dtype=float))
        delay = np.interp(f, F, -np.asarray(inner.phase_deg, dtype=float) / (360.0 * F))
        return gain * np.exp(-2j * np.pi * f * (delay + extra_s))
    tau, delay = fopdt_from_step(inner.t50_s, inner.t90_s)
    s = 2j * np.pi * f
    return np.exp(-s * (delay + extra_s)) / (1.0 + tau * s)


def rate_feedback(law: LawParams, q: float, s: np.ndarray) -> np.ndarray:
    """W(s) = w / Omega for one lateral axis (module docstring), 1/s^... in SI units."""
    m, k1, k2, k3, k4 = law.mass_kg, law.k1, law.k2, law.k3, law.k4
    c3 = m / (k1 * k1 * k2)
    c4 = m * m / (k1 * k1 * k2 * (k1 * k2 + k3))
    a = k1 * k2 / m
    b = (k1 * k2 + k3 + k4) / m
    K = (a + b) / c4
    return -b - K * c3 / s - K / (k1 * s ** 2) - K * q / (m * s ** 3)


def mapping_transfer(rate_mapping: str, lead_s: float, W: np.ndarray, s: np.ndarray) -> np.ndarray:
    """H(s) = Omega_sp / Omega for the mapping (DERIVATION.md section 6)."""
    if rate_mapping == "lead":
        return 1.0 + lead_s * W
    return W / s


def loop_margins(law: LawParams, q: float, inner: InnerLoopResponse, rate_mapping: str, lead_s: float,
                 rate_hz: float = TABLE_RATE_HZ, f_min_hz: float = 0.02, f_max_hz: float | None = None,
                 n: int = 4000) -> LoopMargins:
    """Margins of one lateral axis with Q eigenvalue q (1/m). f_max_hz: the table's top
    frequency by default; without a table, the control rate's Nyquist frequency."""
    top = f_max_hz if f_max_hz is not None else (max(inner.freq_hz) if inner.freq_hz else 0.5 * rate_hz)
    f = np.geomspace(f_min_hz, top, n)
    s = 2j * np.pi * f
    L = -inner_response(inner, f, rate_hz) * mapping_transfer(rate_mapping, lead_s, rate_feedback(law, q, s), s)
    mag = np.abs(L)
    pm, fc = math.inf, None
    for i in np.nonzero(np.diff(np.sign(mag - 1.0)))[0]:
        # interpolate the crossing between samples i and i + 1
        t = (1.0 - mag[i]) / (mag[i + 1] - mag[i])
        li = L[i] + t * (L[i + 1] - L[i])
        ph = math.degrees(math.atan2(li.imag, li.real))   # (-180, 180]
        margin = 180.0 + ph if ph <= 0.0 else ph - 180.0
        if margin < pm:
            pm, fc = margin, float(f[i] + t * (f[i + 1] - f[i]))
    d = np.abs(1.0 + L)
    j = int(np.argmin(d))
    return LoopMargins(pm, fc, float(d[j]), float(f[j]), float(mag[-1]), float(f[-1]), q)


def worst_margins(law: LawParams, q_values, inner: InnerLoopResponse, rate_mapping: str, lead_s: float,
                  rate_hz: float = TABLE_RATE_HZ) -> tuple[LoopMargins, LoopMargins]:
    """(smallest phase margin, smallest modulus margin) over the Q eigenvalues given."""
    ms = [loop_margins(law, float(q), inner, rate_mapping, lead_s, rate_hz) for q in q_values]
    return min(ms, key=lambda x: x.phase_margin_deg), min(ms, key=lambda x: x.modulus_margin)
