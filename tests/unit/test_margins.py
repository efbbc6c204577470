"""The margin rule of the gain checker: the linearised lateral loop through a measured rate loop.

The frequency-domain margins are checked against an independent time-domain simulation of the
same linear loop (a pure delay plus a first-order lag as the inner loop, stepped at 1 kHz), and
the presets against the rule: the old PX4 preset, which limit-cycled on the real PX4, fails it.
"""

import math

import numpy as np
import pytest

from offboard.config import load_config
from offboard.control.backstepping import LawGains, centroid_error, law
from offboard.control.features import desired_bearings_ned
from offboard.control.gains import check_gains
from offboard.control.margins import inner_response, loop_margins, rate_feedback
from offboard.control.params import InnerLoopResponse, LawParams

pytestmark = pytest.mark.unit
G0 = 9.80665
OLD_PX4 = {"gains": {"k1": 1.0, "k2": 3.0, "k3": 4.0, "k4": 4.0}, "control": {"lead_s": 0.05}}


def test_rate_feedback_matches_the_law_linearised_numerically():
    # W(s)'s coefficients are the partial derivatives of the law's w2 at hover at the goal
    cfg = load_config(autopilot="px4")
    p = cfg.controller_params()
    lp, tp = p.law, p.target
    gains = LawGains(lp.mass_kg, lp.k1, lp.k2, lp.k3, lp.k4)
    pbar = desired_bearings_ned(tp.points_ned_m, tp.desired_pos_ned_m)
    sstar = tuple(sum(a * b[i] for a, b in zip(tp.weights, pbar)) for i in range(3))

    def w2(n, vn, th, q):
        c, s = math.cos(th), math.sin(th)
        R = (c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
        pos = (tp.desired_pos_ned_m[0] + n, tp.desired_pos_ned_m[1], tp.desired_pos_ned_m[2])
        bs = []
        for P in tp.points_ned_m:
            d = [P[i] - pos[i] for i in range(3)]
            b = [R[j] * d[0] + R[3 + j] * d[1] + R[6 + j] * d[2] for j in range(3)]
            r = math.sqrt(sum(x * x for x in b))
            bs.append(tuple(x / r for x in b))
        vb = (c * vn, 0.0, s * vn)
        d1 = centroid_error(R, bs, tp.weights, sstar, (1.0, 1.0, lp.depth_gain))
        return law(gains, R, (0.0, q, 0.0), vb, d1, lp.mass_kg * G0, 0.0).w2

    h = 1e-6
    J = [(w2(*[h if j == i else 0.0 for j in range(4)]) - w2(*[-h if j == i else 0.0 for j in range(4)])) / (2 * h)
         for i in range(4)]
    # Q's eigenvalue along north at the goal
    r = [math.dist(P, tp.desired_pos_ned_m) for P in tp.points_ned_m]
    q_n = sum(a * (1 - (b[0]) ** 2) / ri for a, b, ri in zip(tp.weights, pbar, r))
    # W(s) = Jq + Jth / s - g Jv / s^2 - g Jn / s^3 (tilt = Omega/s, v = -g Omega/s^2, n = -g Omega/s^3)
    s = np.array([0.7j, 2.0j, 5.0j])
    expect = J[3] + J[2] / s - G0 * J[1] / s ** 2 - G0 * J[0] / s ** 3
    assert np.allclose(rate_feedback(lp, q_n, s), expect, rtol=1e-5)


def _simulate(lp: LawParams, q: float, delay_s: float, tau_s: float, lead_s: float, t_end_s: float = 30.0) -> np.ndarray:
    """Linear lateral loop in the time domain: the law as state feedback, lead mapping at
    100 Hz, inner loop = pure delay + first-order lag, body integrated at 1 kHz. Returns |n|."""
    m, k1, k2, k3, k4 = lp.mass_kg, lp.k1, lp.k2, lp.k3, lp.k4
    c3 = m / (k1 * k1 * k2)
    c4 = m * m / (k1 * k1 * k2 * (k1 * k2 + k3))
    a, b = k1 * k2 / m, (k1 * k2 + k3 + k4) / m
    K = (a + b) / c4
    dt = 1e-3
    nd = int(round(delay_s / dt))
    buf = [0.0] * (nd + 1)
    n, v, th, om, sp = 0.1, 0.0, 0.0, 0.0, 0.0
    out = []
    for i in range(int(t_end_s / dt)):
        if i % 10 == 0:  # the controller at 100 Hz
            w = -b * om - K * c3 * th + (K / (m * G0)) * ((m / k1) * v + q * n)
            sp = om + lead_s * w
        buf.append(sp)
        delayed = buf.pop(0)
        om += dt * (delayed - om) / tau_s
        th += dt * om
        v += dt * (-G0 * th)
        n += dt * v
        out.append(abs(n))
    return np.asarray(out)


@pytest.mark.parametrize("k1, lead_s, stable", [(0.8, 0.15, True), (1.0, 0.05, False)])
def test_margins_agree_with_a_time_domain_simulation_of_the_same_loop(k1, lead_s, stable):
    lp = LawParams(1.0, k1, 3.0, 3.0 if stable else 4.0, 5.0 if stable else 4.0)
    delay, tau = 0.09, 0.03
    f = np.array([0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0])
    G = np.exp(-2j * np.pi * f * delay) / (1 + 2j * np.pi * f * tau)
    inner = InnerLoopResponse(0.1, 0.15, tuple(f), tuple(np.abs(G)), tuple(np.degrees(np.unwrap(np.angle(G)))))
    # the table reproduces the model it was made from
    assert np.allclose(inner_response(inner, f), G, atol=1e-9)
    mg = loop_margins(lp, 1.8, inner, "lead", lead_s)
    n = _simulate(lp, 1.8, delay, tau, lead_s)
    late, early = n[-5000:].max(), n[:5000].max()
    if stable:
        assert mg.phase_margin_deg > 30.0 and mg.modulus_margin > 0.3
        assert late < 1e-3 * early
    else:
        assert mg.phase_margin_deg < 10.0
        assert late > 0.1 * early   # sustained or growing: no decay worth the name


def test_old_px4_preset_fails_the_margin_rule_and_the_new_presets_pass():
    old = check_gains(load_config(autopilot="px4").replace(**OLD_PX4))
    assert not old.ok and not old.margins_ok
    assert old.phase.phase_margin_deg < 10.0
    assert any("phase margin" in f for f in old.failures())
    for ap in ("px4", "ardupilot"):
        r = check_gains(load_config(autopilot=ap))
        assert r.ok, r.text()
        assert r.phase.phase_margin_deg >= 45.0 and r.modulus.modulus_margin >= 0.5


def test_the_margin_follows_the_measured_table():
    cfg = load_config(autopilot="px4")
    base = check_gains(cfg)
    assert "measured frequency response" in base.text()
    more_lag = [1.3 * p for p in cfg.control.inner_phase_deg]
    worse = check_gains(cfg.replace(control={"inner_phase_deg": more_lag}))
    assert worse.phase.phase_margin_deg < base.phase.phase_margin_deg - 10.0
    assert not worse.ok and base.ok
    # without a table, the step figures' first order plus dead time: here close to the table
    no_table = check_gains(cfg.replace(control={"inner_freq_hz": [], "inner_gain": [], "inner_phase_deg": []}))
    assert "step response" in no_table.text()
    assert abs(no_table.phase.phase_margin_deg - base.phase.phase_margin_deg) < 5.0


def test_more_delay_less_margin():
    lp = LawParams(1.0, 0.8, 3.0, 3.0, 5.0)
    f = (0.5, 1.0, 2.0, 4.0, 6.0)
    pms = []
    for delay in (0.04, 0.07, 0.1, 0.13):
        ph = tuple(-360.0 * x * delay for x in f)
        pms.append(loop_margins(lp, 1.8, InnerLoopResponse(0.1, 0.15, f, (1.0,) * 5, ph), "lead", 0.15).phase_margin_deg)
    assert all(b < a for a, b in zip(pms, pms[1:]))
