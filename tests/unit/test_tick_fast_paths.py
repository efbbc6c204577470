"""The per-tick fast paths equal what they replaced, value for value (NaN, inf, ints, bools,
lists, numpy scalars, wrong lengths and malformed objects included).

The references below are the code before the hot paths were written out (copied verbatim), so
these tests hold the product to bit-identical behaviour, not to a re-derivation of it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from offboard.config import load_config
from offboard.control.backstepping import LawGains, LawOutput, law, law_terms
from offboard.link.assembly import SampleAssembler
from offboard.link.base import LinkStats
from offboard.link.truth import TruthTracker
from offboard.runtime.driver import Driver
from offboard.runtime.report import Metrics, tilt_deg
from offboard.safety import watchdog
from offboard.safety.envelope import clamp_to_envelope
from offboard.safety.watchdog import Watchdog, observation_problem
from offboard.types import Command, Observation

# numpy scalars at the extremes warn on overflow, as intended: the verdicts are what is compared
pytestmark = [pytest.mark.unit, pytest.mark.filterwarnings("ignore::RuntimeWarning")]

# ------------------------------------------------------------------ references (the old code)


def _ref_finite(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def ref_observation_problem(obs) -> str | None:
    try:
        if not _ref_finite(obs.t_s) or obs.t_s < 0.0:
            return "non-finite or negative time stamp"
        q = obs.q_wxyz
        if len(q) != 4 or not all(_ref_finite(c) for c in q):
            return "non-finite attitude"
        if abs(math.sqrt(sum(c * c for c in q)) - 1.0) > watchdog.QUAT_NORM_TOL:
            return "attitude quaternion not unit"
        r = obs.rate_frd_rad_s
        if len(r) != 3 or not all(_ref_finite(c) for c in r):
            return "non-finite body rates"
        if max(abs(c) for c in r) > watchdog.MAX_RATE_RAD_S:
            return "body rates out of range"
        v = obs.vel_ned_m_s
        if len(v) != 3 or not all(_ref_finite(c) for c in v):
            return "non-finite velocity"
        if max(abs(c) for c in v) > watchdog.MAX_SPEED_M_S:
            return "velocity out of range"
        if obs.pos_ned_m is not None:
            p = obs.pos_ned_m
            if len(p) != 3 or not all(_ref_finite(c) for c in p) or max(abs(c) for c in p) > watchdog.MAX_POS_M:
                return "bad position"
        if obs.accel_frd_m_s2 is not None:
            a = obs.accel_frd_m_s2
            if len(a) != 3 or not all(_ref_finite(c) for c in a):
                return "non-finite acceleration"
        if obs.bearings_frd is not None:
            for b in obs.bearings_frd:
                if len(b) != 3 or not all(_ref_finite(c) for c in b):
                    return "non-finite bearing"
                if abs(math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]) - 1.0) > watchdog.MAX_BEARING_NORM_ERR:
                    return "bearing not unit"
    except Exception as exc:  # noqa: BLE001
        return f"malformed sample ({type(exc).__name__})"
    return None


def ref_tilt_deg(q) -> float:
    w, x, y, z = q
    c = 1.0 - 2.0 * (x * x + y * y)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def ref_metrics_update(m: Metrics, rel_s, pos, q, in_servo) -> None:
    e = math.dist(pos, m.goal_ned_m)
    m.error_m = e
    if q is not None:
        m.peak_tilt_deg = max(m.peak_tilt_deg, ref_tilt_deg(q))
    m.min_altitude_m = min(m.min_altitude_m, -pos[2])
    if in_servo:
        if q is not None:
            m.peak_tilt_servo_deg = max(m.peak_tilt_servo_deg, ref_tilt_deg(q))
        m.servo_s = rel_s
        m.final_error_m = e
        if e >= 0.05:
            m.last_violation_s = rel_s
            m.below_since_s = None
        elif m.below_since_s is None:
            m.below_since_s = rel_s


def ref_law(gains, R, rate_frd, vel_frd, delta1, u_n, udot_n_s):
    """backstepping.law as it was (before law_terms)."""
    m = gains.mass_kg
    k1, k2, k3, k4 = gains.k1, gains.k2, gains.k3, gains.k4
    g = gains.gravity_m_s2
    c3 = m / (k1 * k1 * k2)
    c4 = m * m / (k1 * k1 * k2 * (k1 * k2 + k3))
    wx, wy, wz = rate_frd
    d1x, d1y, d1z = delta1
    mk = m / k1
    d2x, d2y, d2z = mk * vel_frd[0] - d1x, mk * vel_frd[1] - d1y, mk * vel_frd[2] - d1z
    # F = -u e3 + m g R^T e3 ; R^T e3 is the third row of R
    mg = m * g
    fx = mg * R[6]
    fy = mg * R[7]
    fz = mg * R[8] - u_n
    d3x, d3y, d3z = c3 * fx + d2x, c3 * fy + d2y, c3 * fz + d2z
    # Fdot + Omega x F = -udot e3 - u (Omega x e3),  Omega x e3 = (wy, -wx, 0)
    d4x = -c4 * u_n * wy + d3x
    d4y = c4 * u_n * wx + d3y
    d4z = -c4 * udot_n_s + d3z
    a = k1 * k2 / m
    b = (k1 * k2 + k3 + k4) / m
    # G_des = (Omega x d3 - a d3 - b d4) / c4 ;  h = G_des + udot (Omega x e3)
    gx = (wy * d3z - wz * d3y - a * d3x - b * d4x) / c4
    gy = (wz * d3x - wx * d3z - a * d3y - b * d4y) / c4
    gz = (wx * d3y - wy * d3x - a * d3z - b * d4z) / c4
    hx = gx + udot_n_s * wy
    hy = gy - udot_n_s * wx
    hz = gz
    L = 0.5 * (d1x * d1x + d1y * d1y + d1z * d1z + d2x * d2x + d2y * d2y + d2z * d2z
               + d3x * d3x + d3y * d3y + d3z * d3z + d4x * d4x + d4y * d4y + d4z * d4z)
    return LawOutput(hy / u_n, -hx / u_n, -hz, delta1, (d2x, d2y, d2z), (d3x, d3y, d3z),
                     (d4x, d4y, d4z), L)


# ------------------------------------------------------------------ strategies

special = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300, -1e300, 35.0, 100.0, 1e5])
flt = st.one_of(st.floats(-2.0, 2.0), st.floats(allow_nan=True, allow_infinity=True), special)
odd = st.one_of(st.integers(-3, 3), st.booleans(), flt.map(np.float64),
                st.floats(width=32, allow_nan=True, allow_infinity=True).map(np.float32), st.none(), st.just("x"))
num = st.one_of(flt, flt, flt, odd)


def unit(n: int):
    """Mostly unit vectors of plain floats (the hot path), sometimes perturbed."""
    def norm(v):
        s = math.sqrt(sum(c * c for c in v))
        return tuple(c / s for c in v) if s > 1e-3 else v
    return st.tuples(*[st.floats(-1, 1)] * n).map(norm)


def vec(n: int, elem=num):
    plain = st.tuples(*[st.floats(-200.0, 200.0)] * n)
    return st.one_of(plain, plain, st.tuples(*[elem] * n), st.lists(elem, min_size=n - 1, max_size=n + 1),
                     st.lists(elem, min_size=n, max_size=n).map(tuple).map(np.array), st.none(), st.just(7))


def quat():
    return st.one_of(unit(4), unit(4), vec(4))


def bearings():
    one = st.one_of(unit(3), unit(3), unit(3), vec(3))
    return st.one_of(st.none(), st.lists(one, max_size=5).map(tuple), st.lists(one, max_size=3), st.just(3))


FIELDS = {"t_s": None, "q_wxyz": 1.0, "rate_frd_rad_s": watchdog.MAX_RATE_RAD_S, "vel_ned_m_s": watchdog.MAX_SPEED_M_S,
          "pos_ned_m": watchdog.MAX_POS_M, "accel_frd_m_s2": 1e3, "bearings_frd": 1.0}


def _valid():
    """A usable sample of plain floats (the written-out path)."""
    def v3(lim):
        return st.tuples(*[st.floats(-lim, lim)] * 3)
    return st.builds(Observation, st.floats(0.0, 1e6), unit(4), v3(30.0), v3(90.0),
                     st.one_of(st.none(), st.lists(unit(3), max_size=4).map(tuple)),
                     st.one_of(st.none(), v3(9e4)), st.one_of(st.none(), v3(150.0)), st.none())


@st.composite
def plain_observations(draw):
    """A valid sample with one to three fields pushed across a bound, to a special value, or
    scaled off unit norm, still plain floats: every verdict of the fast path, in every order."""
    o = draw(_valid())
    for _ in range(draw(st.integers(1, 3))):
        name = draw(st.sampled_from(sorted(FIELDS)))
        lim = FIELDS[name]
        val = getattr(o, name)
        bad = draw(st.one_of(special, st.sampled_from([-1.0, 1.0]).map(lambda s: s * (lim or 1.0) * (1 + 1e-9)),
                             st.floats(-2.0 * (lim or 1.0), 2.0 * (lim or 1.0))))
        if name == "t_s":
            val = bad
        elif name == "bearings_frd":
            bs = list(val or ()) + [draw(unit(3))]
            i = draw(st.integers(0, len(bs) - 1))
            k = draw(st.floats(0.9, 1.1))
            bs[i] = tuple(c * k for c in bs[i]) if draw(st.booleans()) else bs[i][:2] + (bad,)
            val = tuple(bs)
        else:
            val = list(val) if val is not None else [0.0, 0.0, 0.0]
            if name == "q_wxyz" and draw(st.booleans()):
                k = draw(st.floats(0.9, 1.1))
                val = [c * k for c in val]
            else:
                val[draw(st.integers(0, len(val) - 1))] = bad
            val = tuple(val)
        o = dataclasses.replace(o, **{name: val})
    return o


odd_observations = st.builds(
    Observation, st.one_of(st.floats(-1.0, 1e6), num), quat(),
    st.one_of(st.tuples(*[st.floats(-40, 40)] * 3), vec(3)), st.one_of(st.tuples(*[st.floats(-120, 120)] * 3), vec(3)),
    bearings(), st.one_of(st.none(), st.tuples(*[st.floats(-2e5, 2e5)] * 3), vec(3)),
    st.one_of(st.none(), st.tuples(*[st.floats(-200, 200)] * 3), vec(3)), st.none())


# ------------------------------------------------------------------ the tests


@settings(max_examples=400, deadline=None)
@given(obs=st.one_of(_valid(), plain_observations(), plain_observations(), odd_observations))
def test_observation_problem_is_the_old_verdict_for_any_sample(obs):
    assert observation_problem(obs) == ref_observation_problem(obs)


def test_observation_problem_on_objects_that_are_not_observations():
    class Odd:
        t_s = 1.0
        q_wxyz = (1.0, 0.0, 0.0, 0.0)

        @property
        def rate_frd_rad_s(self):
            raise RuntimeError("boom")

    for o in (None, object(), Odd(), 3):
        assert observation_problem(o) == ref_observation_problem(o)


@settings(max_examples=120, deadline=None)
@given(t=st.one_of(st.floats(0, 10), num), vel=vec(3), pos=vec(3), acc=vec(3),
       ta=st.one_of(st.floats(0, 10), num), q=quat(), rate=vec(3))
def test_assembler_fast_paths_equal_the_general_case(t, vel, pos, acc, ta, q, rate):
    """Tuples take the written-out path, lists of the same values the general one."""
    def run(as_list: bool):
        asm = SampleAssembler(LinkStats())
        conv = (lambda v: list(v) if isinstance(v, tuple) else v) if as_list else (lambda v: v)
        out = []
        for call in (lambda: asm.on_posvel(t, conv(vel), conv(pos)), lambda: asm.on_imu(ta, conv(acc)),
                     lambda: asm.attitude(t, q, rate, 2.0)):
            try:
                out.append(call())
            except Exception as exc:  # noqa: BLE001 - what raises must raise alike
                out.append(type(exc).__name__)
        return repr((out, asm.posvel, asm.imu, asm.last_drop_reason, asm.stats, asm.newest_t_s, asm.last_sample_t))
    assert run(False) == run(True)


@settings(max_examples=120, deadline=None)
@given(t=st.one_of(st.floats(0, 10), num), lat=st.one_of(st.floats(-100, 100), num),
       lon=st.one_of(st.floats(-400, 400), num), alt=st.one_of(st.floats(-10, 500), num),
       vel=st.one_of(st.tuples(*[st.floats(-5, 5)] * 3), vec(3)), q=quat(),
       est=st.one_of(st.none(), st.tuples(*[st.floats(-5, 5)] * 3)))
def test_truth_fast_path_equals_the_general_case(t, lat, lon, alt, vel, q, est):
    """A float 4-tuple quaternion takes the written-out path, a list of it the general one."""
    def run(as_list: bool):
        tr = TruthTracker()
        qq = list(q) if as_list and isinstance(q, tuple) else q
        try:
            s = tr._make(t, 1.0, lat, lon, alt, vel, qq, est)
        except Exception as exc:  # noqa: BLE001
            s = type(exc).__name__
        return repr((s, tr.origin, tr._anchor, tr.count, tr.dropped))
    assert run(False) == run(True)


def _ref_clamp(cmd, obs, limits, hover_norm):
    """clamp_to_envelope as it was (its _finite included)."""
    from offboard.safety.envelope import TILT_RATE_TOL, WIRE_MARGIN, level_hold_command

    def fin(*xs):
        return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)
    try:
        wx, wy, wz = (float(c) for c in cmd.rate_frd_rad_s)
        th = float(cmd.thrust_norm)
    except Exception:  # noqa: BLE001
        return level_hold_command(obs, hover_norm, limits), True
    if not fin(wx, wy, wz, th):
        return level_hold_command(obs, hover_norm, limits), True
    changed = False
    if obs is not None and len(obs.q_wxyz) == 4 and fin(*obs.q_wxyz):
        w, x, y, z = obs.q_wxyz
        n2 = w * w + x * x + y * y + z * z
        if n2 > 1e-12:
            gb1, gb2 = 2.0 * (x * z - w * y) / n2, 2.0 * (y * z + w * x) / n2
            gb3 = 1.0 - 2.0 * (x * x + y * y) / n2
            if gb3 < math.cos(math.radians(limits.max_tilt_deg)):
                dcos = gb1 * wy - gb2 * wx
                nn = gb1 * gb1 + gb2 * gb2
                if dcos < -TILT_RATE_TOL and nn > 1e-12:
                    k = dcos / nn
                    wx, wy = wx + k * gb2, wy - k * gb1
                    changed = True
    mr = limits.max_rate_rad_s * (1.0 - WIRE_MARGIN)
    nxy = math.hypot(wx, wy)
    if nxy > mr:
        wx, wy, changed = wx * mr / nxy, wy * mr / nxy, True
    my = limits.max_yaw_rate_rad_s * (1.0 - WIRE_MARGIN)
    if abs(wz) > my:
        wz, changed = math.copysign(my, wz), True
    lo = limits.thrust_min_norm + WIRE_MARGIN
    hi = limits.thrust_max_norm - WIRE_MARGIN
    if th < lo or th > hi:
        th, changed = min(max(th, lo), hi), True
    if not changed:
        return cmd, False
    return Command(cmd.t_s, (wx, wy, wz), th), True


LIMITS = load_config(autopilot="px4").limits
rates = st.one_of(st.tuples(*[st.floats(-5, 5)] * 3), vec(3), st.just("abc"))


@settings(max_examples=200, deadline=None)
@given(r=rates, th=st.one_of(st.floats(-0.5, 1.5), num), q=st.one_of(quat(), st.tuples(*[st.floats(-1, 1)] * 4)),
       hover=st.one_of(st.floats(0, 1), num))
def test_clamp_to_envelope_is_the_old_gate(r, th, q, hover):
    cmd = Command(0.5, r, th)
    obs = Observation(0.5, q, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for o in (obs, None):
        assert _outcome(clamp_to_envelope, cmd, o, LIMITS, hover) == _outcome(_ref_clamp, cmd, o, LIMITS, hover)


def _outcome(fn, *args) -> str:
    """What fn returned, or the exception it raised (a malformed attitude raises in both)."""
    try:
        return repr(fn(*args))
    except Exception as exc:  # noqa: BLE001
        return type(exc).__name__


@settings(max_examples=100, deadline=None)
@given(steps=st.lists(st.tuples(st.floats(0, 10), st.tuples(*[st.floats(-3, 3)] * 3),
                                st.one_of(st.none(), unit(4), st.tuples(*[flt] * 4)),
                                st.booleans()), max_size=12))
def test_metrics_update_and_tilt_are_the_old_ones(steps):
    a, b = Metrics((0.0, 0.0, -2.0)), Metrics((0.0, 0.0, -2.0))
    for rel, pos, q, servo in steps:
        a.update(rel, pos, q, servo)
        ref_metrics_update(b, rel, pos, q, servo)
        if q is not None:
            assert repr(tilt_deg(q)) == repr(ref_tilt_deg(q))
    assert repr(a) == repr(b)


@settings(max_examples=100, deadline=None)
@given(q=unit(4), rate=st.tuples(*[st.floats(-3, 3)] * 3), vel=st.tuples(*[st.floats(-3, 3)] * 3),
       d1=st.tuples(*[st.floats(-1, 1)] * 3), u=st.floats(0.5, 40), ud=st.floats(-20, 20))
def test_law_terms_are_law_field_for_field(q, rate, vel, d1, u, ud):
    from offboard.frames import quat_to_rot

    g = LawGains(1.5, 1.2, 2.0, 3.0, 4.0)
    R = quat_to_rot(q)
    out = law(g, R, rate, vel, d1, u, ud)
    assert law_terms(g, R, rate, vel, d1, u, ud) == tuple(getattr(out, f.name) for f in dataclasses.fields(out))
    # law() is now built from law_terms(): the arithmetic itself against the law as it was
    assert repr(out) == repr(ref_law(g, R, rate, vel, d1, u, ud))


def test_the_all_well_verdict_is_shared_and_frozen():
    w = Watchdog()
    w.arm(0.0)
    w.note_rx(0.0)
    w.note_observation(0.0, True)
    v = w.check(0.1)
    assert v.problem is None and v.message == "" and w.check(0.2) is v
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.problem = "link-lost"  # type: ignore[misc]


class _Link:
    def __init__(self, obs):
        self.obs = obs

    def poll(self, now_s):
        return list(self.obs)


class _ObsSub(Observation):
    __slots__ = ()


@pytest.mark.parametrize("cls", [Observation, _ObsSub])
@pytest.mark.parametrize("t_host", [None, 3.5])
@pytest.mark.parametrize("bear", [None, ((0.0, 0.0, 1.0),), "raise"])
def test_driver_builds_what_dataclasses_replace_built(cls, t_host, bear):
    o = cls(1.0, (1.0, 0.0, 0.0, 0.0), (0.1, 0.2, 0.3), (0.4, 0.5, 0.6), None, (1.0, 2.0, 3.0), (0.0, 0.0, -9.8),
            t_host)

    def cam(obs):
        if bear == "raise":
            raise ValueError("camera")
        return bear
    d = Driver(None, _Link([o]), cam)
    assert d.poll(7.0)
    want = dataclasses.replace(o, bearings_frd=None if bear == "raise" else bear)
    if want.t_host_s is None:
        want = dataclasses.replace(want, t_host_s=7.0)
    got = d.pending_obs
    assert type(got) is type(want) and got == want
    assert d.bearing_errors == (1 if bear == "raise" else 0)


@pytest.mark.parametrize("name", sorted(set(FIELDS) - {"accel_frd_m_s2"}))   # (acceleration: no bound here)
def test_observation_problem_at_each_bound_and_one_ulp_past_it(name):
    """Exactly at a bound and the next float either side: the same verdicts as before."""
    base = Observation(1.0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ((0.0, 0.0, 1.0),),
                       (0.0, 0.0, 0.0), (0.0, 0.0, -9.8), None)
    tol = {"q_wxyz": watchdog.QUAT_NORM_TOL, "bearings_frd": watchdog.MAX_BEARING_NORM_ERR}
    lim = FIELDS[name]
    seen = set()
    for edge in ([0.0] if lim is None else [1.0 + tol[name], 1.0 - tol[name]] if name in tol else [lim, -lim]):
        for x in (math.nextafter(edge, -math.inf), edge, math.nextafter(edge, math.inf)):
            if name == "t_s":
                o = dataclasses.replace(base, t_s=x)
            elif name == "q_wxyz":
                o = dataclasses.replace(base, q_wxyz=(x, 0.0, 0.0, 0.0))
            elif name == "bearings_frd":
                o = dataclasses.replace(base, bearings_frd=((0.0, 0.0, 1.0), (0.0, x, 0.0)))
            else:
                o = dataclasses.replace(base, **{name: (0.0, 0.0, x)})
            got = observation_problem(o)
            assert got == ref_observation_problem(o)
            seen.add(got)
    assert len(seen) == 2   # the bound is really crossed: usable on one side, refused on the other
