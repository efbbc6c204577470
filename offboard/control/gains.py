"""The gain checker: Theorem 1, the 12x12 quadratic form, and the loop through the inner loop.

Q bounds come from the target geometry and the depth bounds: Q = sum alpha_i pi_i / r_i is
sampled over camera positions inside a cone (gains.view_cone_deg) above the target centre
with every point's range in [depth_min_m, depth_max_m]; eigenvalues do not depend on the
attitude, so positions suffice. With the conditioned feature the law sees Qc = A Q (A =
diag(1, 1, depth_gain) in NED), which is not symmetric: Theorem 1 is stated for symmetric Q,
so the quadratic-form check (on every sampled Qc) is then the one that decides.

Quadratic form: with x = (d1, d2, d3, d4), (m/k1) L' = x^T A(Q) x, where A(Q) is the error
dynamics matrix of offboard/control/DERIVATION.md section 5 (skew terms drop out of L'). L' < 0 for all x iff the
symmetric part S = -(A + A^T)/2 is positive definite. For symmetric Q, A decouples along Q's
eigenvectors into 4x4 blocks affine in the eigenvalue q, so checking q = lam_min and
q = lam_max covers the whole range (positive definite matrices form a convex set).

Through the autopilot (offboard/control/DERIVATION.md section 8): Theorem 1 is for the law
applied as angular accelerations. Flown through a rate loop the lateral loops see its delay
and roll-off; the rule is a phase margin and a modulus margin of the linearised lateral loop
through the autopilot's measured frequency response (control.inner_* in the presets), over
the Q eigenvalues sampled, plus the control rate resolving the fastest mode.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from offboard.control.adaptation import TIMESCALE_FACTOR, lyapunov_rate_bound, timescale_rate_bound
from offboard.control.features import validate_view
from offboard.control.margins import LoopMargins, fopdt_from_step, worst_margins
from offboard.control.params import GainCheckParams

# The control rate must resolve the fastest closed-loop mode (a discrete-time rule the
# continuous margins do not see).
MAX_FAST_MODE_X_DT = 0.8      # |lambda_fast| * control period
__all__ = ["GainReport", "Inequality", "check_gains", "error_dynamics_matrix", "fopdt_from_step",
           "qform_min_eig", "sample_q", "schedule_for_rate", "theorem1"]


@dataclass
class Inequality:
    name: str
    lhs: float
    rhs: float

    @property
    def holds(self) -> bool:
        return self.lhs > self.rhs

    @property
    def margin(self) -> float:
        return self.lhs - self.rhs


@dataclass
class GainReport:
    lam_min: float
    lam_max: float
    inequalities: list[Inequality]
    qform_min_eig: float
    qform_samples: int
    slowest_mode_1_s: float
    fastest_mode_1_s: float
    inner_lag_s: float
    control_dt_s: float
    feature: str
    phase: LoopMargins | None = None        # the lateral loop with the smallest phase margin
    modulus: LoopMargins | None = None      # ... with the smallest modulus margin
    min_phase_margin_deg: float = 45.0
    min_modulus_margin: float = 0.5
    notes: list[str] = field(default_factory=list)
    # the disturbance estimate's gamma and its two bounds (adaptation.py); None: estimate off
    disturbance_rate: float | None = None
    disturbance_rate_lyapunov: float = math.inf
    disturbance_rate_timescale: float = math.inf

    @property
    def adaptation_ok(self) -> bool:
        r = self.disturbance_rate
        return r is None or r <= min(self.disturbance_rate_lyapunov, self.disturbance_rate_timescale)

    @property
    def theorem1_ok(self) -> bool:
        return all(i.holds for i in self.inequalities)

    @property
    def qform_ok(self) -> bool:
        return self.qform_min_eig > 0.0

    @property
    def margins_ok(self) -> bool:
        """The lateral loops through the inner loop keep their phase and modulus margins, and
        the loop gain is below 1 at the highest frequency the response is known at."""
        if self.phase is None or self.modulus is None:
            return True
        return (self.phase.phase_margin_deg >= self.min_phase_margin_deg
                and self.modulus.modulus_margin >= self.min_modulus_margin
                and self.phase.top_gain < 1.0 and self.modulus.top_gain < 1.0)

    @property
    def timescale_ok(self) -> bool:
        """The time-scale rule: margins through the inner loop, and the control rate."""
        return self.margins_ok and self.fastest_mode_1_s * self.control_dt_s <= MAX_FAST_MODE_X_DT

    @property
    def ok(self) -> bool:
        # Theorem 1 is sufficient for symmetric Q only; the quadratic form decides otherwise
        t1 = self.theorem1_ok if self.feature == "centroid" else True
        return t1 and self.qform_ok and self.timescale_ok and self.adaptation_ok

    def failures(self) -> list[str]:
        out = []
        if self.feature == "centroid":
            for i in self.inequalities:
                if not i.holds:
                    out.append(f"{i.name} fails: {i.lhs:.4g} <= {i.rhs:.4g} (short by {-i.margin:.4g})")
        if not self.qform_ok:
            out.append(f"12x12 quadratic form not negative definite (min eigenvalue of -sym(A) {self.qform_min_eig:.3g})")
        ph, mo = self.phase, self.modulus
        if ph is not None and ph.phase_margin_deg < self.min_phase_margin_deg:
            out.append(f"too fast for the inner loop: phase margin {ph.phase_margin_deg:.1f} deg at "
                       f"{ph.crossover_hz:.2f} Hz (q {ph.q:.3g}) < {self.min_phase_margin_deg:g} deg")
        if mo is not None and mo.modulus_margin < self.min_modulus_margin:
            out.append(f"too fast for the inner loop: modulus margin {mo.modulus_margin:.2f} at "
                       f"{mo.modulus_hz:.2f} Hz (q {mo.q:.3g}) < {self.min_modulus_margin:g}")
        if ph is not None and max(ph.top_gain, mo.top_gain) >= 1.0:
            out.append(f"too fast for the inner loop: loop gain {max(ph.top_gain, mo.top_gain):.2f} >= 1 at "
                       f"{ph.top_hz:.2f} Hz, the highest frequency the inner loop is known at")
        dtr = self.fastest_mode_1_s * self.control_dt_s
        if dtr > MAX_FAST_MODE_X_DT:
            out.append(f"fastest mode {self.fastest_mode_1_s:.3g} 1/s too fast for the control rate "
                       f"(x dt {self.control_dt_s:.3g} s = {dtr:.2f} > {MAX_FAST_MODE_X_DT})")
        if not self.adaptation_ok:
            out.append(f"disturbance_rate {self.disturbance_rate:.3g} too fast: L_a' < 0 needs <= "
                       f"{self.disturbance_rate_lyapunov:.3g}, time-scale separation <= {self.disturbance_rate_timescale:.3g}")
        return out

    def text(self) -> str:
        yes = lambda b: "ok  " if b else "FAIL"  # noqa: E731
        lines = [f"feature: {self.feature}",
                 f"Q bounds: lam_min = {self.lam_min:.4g}, lam_max = {self.lam_max:.4g}, "
                 f"lam_max/lam_min = {self.lam_max / self.lam_min:.3g}"]
        for i in self.inequalities:
            mark = yes(i.holds) if self.feature == "centroid" else "info"
            lines.append(f"  [{mark}] {i.name}: {i.lhs:.4g} > {i.rhs:.4g} (margin {i.margin:+.4g})")
        if self.feature != "centroid":
            lines.append("  (Theorem 1 assumes a symmetric Q; the conditioned feature's is not, so the quadratic form decides)")
        lines.append(f"  [{yes(self.qform_ok)}] 12x12 quadratic form negative definite over {self.qform_samples} "
                     f"Q samples: min eigenvalue of -sym(A) = {self.qform_min_eig:.4g}")
        if self.phase is not None:
            ph, mo = self.phase, self.modulus
            pm = (f"{ph.phase_margin_deg:.1f} deg at {ph.crossover_hz:.2f} Hz" if ph.crossover_hz is not None
                  else f"- (no gain crossover up to {ph.top_hz:.2f} Hz)")
            lines.append(f"  [{yes(self.margins_ok)}] lateral loop through the inner loop: phase margin "
                         f"{pm} (>= {self.min_phase_margin_deg:g}), modulus margin "
                         f"{mo.modulus_margin:.2f} at {mo.modulus_hz:.2f} Hz (>= {self.min_modulus_margin:g}), "
                         f"loop gain {max(ph.top_gain, mo.top_gain):.2f} at {ph.top_hz:.2f} Hz (< 1)")
        dtr = self.fastest_mode_1_s * self.control_dt_s
        lines.append(f"  [{yes(dtr <= MAX_FAST_MODE_X_DT)}] time scales: slowest mode {self.slowest_mode_1_s:.3g} 1/s "
                     f"(tau {1 / self.slowest_mode_1_s:.3g} s), fastest {self.fastest_mode_1_s:.3g} 1/s; "
                     f"x dt {self.control_dt_s:.3g} s = {dtr:.2f} (<= {MAX_FAST_MODE_X_DT})")
        if self.disturbance_rate is not None:
            lines.append(f"  [{yes(self.adaptation_ok)}] disturbance estimate: rate {self.disturbance_rate:.3g} <= "
                         f"{self.disturbance_rate_lyapunov:.3g} (L_a' < 0) and <= {self.disturbance_rate_timescale:.3g} "
                         f"(its slow mode {TIMESCALE_FACTOR:g}x below the slowest servo mode)")
        lines.extend(f"  note: {n}" for n in self.notes)
        lines.append("all hold" if self.ok else "NOT OK: " + "; ".join(self.failures()))
        return "\n".join(lines)


def error_dynamics_matrix(Q: np.ndarray, k1: float, k2: float, k3: float, k4: float) -> np.ndarray:
    """A(Q) with (m/k1) x' = A x + skew terms, x = (d1, d2, d3, d4) in R^12."""
    n = Q.shape[0]
    I = np.eye(n)
    K = k2 * I - Q
    a = (k1 * k2 + k3) / k1
    # filled block by block: np.block's generality costs more than the eigenvalues taken of it
    A = np.zeros((4 * n, 4 * n))
    for r, row in enumerate((
        (-Q, -Q, None, None),
        (Q, -K, k2 * I, None),
        (Q, -K, -(k3 / k1) * I, a * I),
        (Q, -K, -a * I, -(k4 / k1) * I),
    )):
        for c, block in enumerate(row):
            if block is not None:
                A[r * n:(r + 1) * n, c * n:(c + 1) * n] = block
    return A


def qform_min_eig(Q: np.ndarray, k1: float, k2: float, k3: float, k4: float) -> float:
    A = error_dynamics_matrix(np.atleast_2d(Q), k1, k2, k3, k4)
    return float(np.linalg.eigvalsh(-(A + A.T) / 2).min())


def theorem1(lam_min: float, lam_max: float, k1: float, k2: float, k3: float, k4: float) -> list[Inequality]:
    out = [Inequality("k1 > 0", k1, 0.0), Inequality("k2 > lam_max", k2, lam_max)]
    if k2 > lam_max:
        out.append(Inequality("k3 > k1 lam_max (1/lam_min + 1/(k2 - lam_min))", k3,
                              k1 * lam_max * (1 / lam_min + 1 / (k2 - lam_min))))
        out.append(Inequality("k4 > k1 (lam_max/lam_min + (k2 - lam_min)/(k2 - lam_max))", k4,
                              k1 * (lam_max / lam_min + (k2 - lam_min) / (k2 - lam_max))))
    else:
        out.append(Inequality("k3 > k1 lam_max (1/lam_min + 1/(k2 - lam_min))", k3, math.inf))
        out.append(Inequality("k4 > k1 (lam_max/lam_min + (k2 - lam_min)/(k2 - lam_max))", k4, math.inf))
    return out


def _gain_check_params(params) -> GainCheckParams:
    """A GainCheckParams as given, or built by the object's `gain_check_params()` (a Config)."""
    return params if isinstance(params, GainCheckParams) else params.gain_check_params()


def sample_q(params, n_theta: int = 6, n_phi: int = 12, n_dist: int = 15) -> list[np.ndarray]:
    """Q (NED, plain centroid) at camera positions allowed by the depth bounds and view cone.
    params: GainCheckParams (or an object with gain_check_params())."""
    g = _gain_check_params(params)
    pts = np.asarray(g.target.points_ned_m, dtype=float)
    w = np.asarray(g.target.weights)
    centre = (w[:, None] * pts).sum(0) / w.sum()
    rho = float(np.linalg.norm(pts - centre, axis=1).max())
    cone = math.radians(g.view_cone_deg)
    out = []
    for th in np.linspace(0.0, cone, n_theta) if cone > 0 else [0.0]:
        for ph in (np.linspace(0, 2 * math.pi, n_phi, endpoint=False) if th > 0 else [0.0]):
            direction = np.array([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), -math.cos(th)])
            for d in np.linspace(max(g.depth_min_m - rho, 1e-3), g.depth_max_m + rho, n_dist):
                c = centre + d * direction
                rel = pts - c
                r = np.linalg.norm(rel, axis=1)
                if r.min() < g.depth_min_m - 1e-9 or r.max() > g.depth_max_m + 1e-9:
                    continue
                p = rel / r[:, None]
                Q = sum(wi * (np.eye(3) - np.outer(pi, pi)) / ri for wi, pi, ri in zip(w, p, r))
                out.append(Q)
    return out


def check_gains(params) -> GainReport:
    """Every check on one parameter set; never raises for a valid one.

    params: GainCheckParams, or any object with a `gain_check_params()` method (a Config).
    Raises GeometryError (offboard.control.features.validate_view) for a desired pose the
    servo cannot reach: the gains of an impossible view are not worth checking."""
    g = _gain_check_params(params)
    t = g.target
    validate_view(t.points_ned_m, t.weights, t.desired_pos_ned_m, t.optical_axis_ned, t.fov_deg)
    lp = g.law
    k1, k2, k3, k4, m = lp.k1, lp.k2, lp.k3, lp.k4, lp.mass_kg
    notes = []
    Qs = sample_q(g)
    if not Qs:
        notes.append("no camera position satisfies the depth bounds: used the analytic bounds only")
        w = np.asarray(g.target.weights)
        lam_max = float(w.sum() / g.depth_min_m)
        lam_min = 1e-9
        Qs = [np.diag([lam_min, lam_max, lam_max])]
    A_ned = np.diag([1.0, 1.0, lp.depth_gain]) if lp.feature == "conditioned" else np.eye(3)
    Qc = [A_ned @ Q for Q in Qs]
    if lp.feature == "centroid":
        eigs = np.array([np.linalg.eigvalsh(Q) for Q in Qs])
    else:  # bounds on the symmetric part, for the report
        eigs = np.array([np.linalg.eigvalsh((Q + Q.T) / 2) for Q in Qc])
    lam_min, lam_max = float(eigs.min()), float(eigs.max())
    ineq = theorem1(lam_min, lam_max, k1, k2, k3, k4)
    if lp.feature == "centroid":
        qmin = min(qform_min_eig(np.array([[q]]), k1, k2, k3, k4) for q in (lam_min, lam_max))
    else:
        qmin = min(qform_min_eig(Q, k1, k2, k3, k4) for Q in Qc)
    # time scales of the error dynamics (k1/m) A over the sampled range
    rates = []
    for Q in (Qc if lp.feature != "centroid" else [np.array([[lam_min]]), np.array([[lam_max]])]):
        ev = np.linalg.eigvals((k1 / m) * error_dynamics_matrix(np.atleast_2d(Q), k1, k2, k3, k4))
        rates.append(ev)
    ev = np.concatenate(rates)
    slow = float(np.abs(ev.real).min())
    fast = float(np.abs(ev).max())
    tau, delay = fopdt_from_step(g.inner.t50_s, g.inner.t90_s)
    lag = tau + delay
    if g.inner.freq_hz:
        notes.append(f"inner loop from its measured frequency response ({len(g.inner.freq_hz)} points, "
                     f"{min(g.inner.freq_hz):g}-{max(g.inner.freq_hz):g} Hz)")
    else:
        notes.append(f"inner loop from its step response (t50 {g.inner.t50_s:.3g} s, t90 "
                     f"{g.inner.t90_s:.3g} s): first order {tau:.3g} s plus dead time {delay:.3g} s")
    # the lateral axes see Q's eigenvalues (the conditioning scales only the vertical one)
    plain = np.array([np.linalg.eigvalsh(Q) for Q in Qs])
    qs = np.linspace(float(plain.min()), float(plain.max()), 5)
    phase, modulus = worst_margins(lp, qs, g.inner, g.mapping.rate_mapping, g.mapping.lead_s, g.rate_hz)
    rep = GainReport(lam_min, lam_max, ineq, qmin, len(Qc), slow, fast, lag,
                     1.0 / g.rate_hz, lp.feature, phase, modulus, g.min_phase_margin_deg,
                     g.min_modulus_margin, notes)
    if g.disturbance.enabled:
        As = [error_dynamics_matrix(Q, k1, k2, k3, k4) for Q in Qc]
        rep.disturbance_rate = g.disturbance.rate
        rep.disturbance_rate_lyapunov = lyapunov_rate_bound(As, m, k1, k2)
        rep.disturbance_rate_timescale = timescale_rate_bound(As, m, k1, slow)
    return rep


# Rate scheduling (DERIVATION.md section 8): a control rate below the inner-loop table's adds
# half its extra period of delay, which the preset's margins may not hold. k1 is the gain that
# moves the lateral crossover down without touching the lead mapping fitted to the autopilot.
K1_SCHEDULE_STEP = 0.9        # each try lowers k1 by this factor
K1_SCHEDULE_FLOOR = 0.4       # ... down to this fraction of the configured k1
SCHEDULE_ADAPT_FRACTION = 0.8  # a scheduled disturbance rate keeps this fraction of its bound at most


@functools.lru_cache(maxsize=64)
def schedule_for_rate(params: GainCheckParams) -> GainCheckParams | None:
    """The gains to fly at params.rate_hz, for the checks the control rate enters (the loop
    margins through the inner loop and the fastest mode per period, GainReport.timescale_ok):
    params itself when they hold; else k1 lowered in steps of K1_SCHEDULE_STEP, the first that
    holds them, with the disturbance rate times (k1'/k1)^3 (the estimate's time constant
    3 k1^3 / (gamma m) stays, ESTIMATOR.md section 3) and at most SCHEDULE_ADAPT_FRACTION of
    its bounds at k1'. None when no k1 down to K1_SCHEDULE_FLOOR x k1 holds them. The checks
    the rate does not enter (Theorem 1, the quadratic form) are the config's own."""
    if check_gains(params).timescale_ok:
        return params
    lp, dp = params.law, params.disturbance
    k1 = lp.k1 * K1_SCHEDULE_STEP
    while k1 >= K1_SCHEDULE_FLOOR * lp.k1 - 1e-12:
        cand = dataclasses.replace(params, law=dataclasses.replace(lp, k1=round(k1, 4)))
        rep = check_gains(cand)
        if rep.timescale_ok:
            rate = dp.rate * (cand.law.k1 / lp.k1) ** 3
            bound = min(rep.disturbance_rate_lyapunov, rep.disturbance_rate_timescale)
            if bound > 0.0:
                rate = min(rate, SCHEDULE_ADAPT_FRACTION * bound)
            return dataclasses.replace(cand, disturbance=dataclasses.replace(dp, rate=round(rate, 5)))
        k1 *= K1_SCHEDULE_STEP
    return None
