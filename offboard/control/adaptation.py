"""How fast the disturbance estimate may adapt (offboard/control/ESTIMATOR.md section 3).

Two bounds on gamma, both required by the gain check when `[estimator] disturbance` is on:

- Lyapunov: the law's force moves with d_hat, which leaves c3 (gamma / k1) d3 . (d2 + d3 + d4)
  in L_a'. L_a' < 0 needs sym((k1/m) A(Q) + (c3 gamma / k1) E) negative definite for every
  sampled Q, with x^T E x = d3 . (d2 + d3 + d4). The largest such gamma, by bisection (the
  form is affine in gamma, so the set of good gammas is an interval from 0).
- Time-scale separation (the margin rule's premise): with the servo at its quasi-steady state
  for a disturbance error d~, x = -(m / k1^2) A^-1 B d~ (B stacks 0, I, I, I), so the slow
  dynamics are d~' = (gamma m / k1^3) B^T A^-1 B d~. Their fastest rate must be at most the
  servo's slowest mode / TIMESCALE_FACTOR: the margin rule certifies the fast loop, and the
  integrator stays out of its crossover.

Pure: numpy only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

TIMESCALE_FACTOR = 3.0   # as for the IMU estimator's separation from the servo (ESTIMATOR.md)


def _residual_form() -> np.ndarray:
    Z, I = np.zeros((3, 3)), np.eye(3)
    E = np.block([[Z, Z, Z, Z], [Z, Z, Z, Z], [Z, I, I, I], [Z, Z, Z, Z]])
    return (E + E.T) / 2.0


def lyapunov_rate_bound(As: Sequence[np.ndarray], mass_kg: float, k1: float, k2: float,
                        hi: float = 1e3, iters: int = 50) -> float:
    """Largest gamma (N^2/s) keeping L_a' negative definite over the error matrices As (12x12)."""
    c3 = mass_kg / (k1 * k1 * k2)
    Es = _residual_form()
    # one stacked eigvalsh per gamma: a call per 12x12 matrix costs more in overhead than in LAPACK
    syms = np.stack([(k1 / mass_kg) * (A + A.T) / 2.0 for A in As])

    def ok(gamma: float) -> bool:
        return bool(np.linalg.eigvalsh(syms + (c3 * gamma / k1) * Es).max() < 0.0)

    if not ok(0.0):
        return 0.0
    lo = 0.0
    if ok(hi):
        return hi
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def slow_rate_per_gamma(As: Sequence[np.ndarray], mass_kg: float, k1: float) -> float:
    """Largest |eigenvalue| of (m / k1^3) B^T A^-1 B over As (1/s per unit gamma)."""
    B = np.vstack([np.zeros((3, 3)), np.eye(3), np.eye(3), np.eye(3)])
    worst = 0.0
    for A in As:
        M = (mass_kg / k1 ** 3) * B.T @ np.linalg.solve(A, B)
        worst = max(worst, float(np.abs(np.linalg.eigvals(M)).max()))
    return worst


def timescale_rate_bound(As: Sequence[np.ndarray], mass_kg: float, k1: float, slowest_mode_1_s: float) -> float:
    """Largest gamma (N^2/s) whose slow disturbance mode is TIMESCALE_FACTOR below the servo's slowest."""
    per = slow_rate_per_gamma(As, mass_kg, k1)
    return slowest_mode_1_s / TIMESCALE_FACTOR / per if per > 0.0 else float("inf")
