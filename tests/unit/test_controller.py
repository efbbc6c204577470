"""Per-tick safety of the controller: any input gives a finite command inside the envelope."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from offboard.config import load_config
from offboard.control.controller import Controller
from offboard.safety.envelope import command_in_envelope
from offboard.types import SAT_THRUST_HIGH, Observation

CFG = load_config()
pytestmark = pytest.mark.unit


def _bearings(pos, points=CFG.target.points_m):
    out = []
    for p in points:
        d = [p[i] - pos[i] for i in range(3)]
        n = math.sqrt(sum(x * x for x in d))
        out.append(tuple(x / n for x in d))
    return tuple(out)


def _obs(t, pos=(1.5, -1.0, -3.0), q=(1.0, 0, 0, 0), rate=(0, 0, 0), vel=(0, 0, 0), bearings="auto"):
    return Observation(t, q, rate, vel, _bearings(pos) if bearings == "auto" else bearings)


def test_first_step_points_toward_the_target():
    c = Controller(CFG)
    c.reset(_obs(0.0))
    c.step(_obs(0.0))
    # a second in, when the engagement blend's reference has started towards the goal
    cmd, st_ = c.step(_obs(1.0))
    # north of and west of the goal: pitch up (accelerate south) and roll right (east)
    assert cmd.rate_frd_rad_s[1] > 0 and cmd.rate_frd_rad_s[0] > 0
    assert command_in_envelope(cmd, CFG.limits)
    assert st_.L > 0 and "fault" not in st_.extra


def test_at_the_goal_it_commands_hover():
    c = Controller(CFG, hover_thrust_norm=0.4)
    c.reset(_obs(0.0, pos=CFG.desired.position_m))
    cmd, st_ = c.step(_obs(0.01, pos=CFG.desired.position_m))
    assert max(abs(x) for x in cmd.rate_frd_rad_s) < 1e-9
    assert abs(cmd.thrust_norm - 0.4) < 1e-9 and st_.L < 1e-20


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=300, deadline=None)
@given(q=st.tuples(finite, finite, finite, finite), rate=st.tuples(finite, finite, finite),
       vel=st.tuples(finite, finite, finite), t=finite,
       bearing=st.tuples(finite, finite, finite), nb=st.integers(0, 6))
def test_hostile_observations_never_raise_nor_leave_the_envelope(q, rate, vel, t, bearing, nb):
    c = Controller(CFG)
    c.reset(_obs(0.0))
    for bearings in (None, (bearing,) * nb):
        cmd, status = c.step(Observation(t, q, rate, vel, bearings))
        assert command_in_envelope(cmd, CFG.limits), cmd


def test_missing_target_gives_level_hold():
    c = Controller(CFG, hover_thrust_norm=0.45)
    c.reset(_obs(0.0))
    roll = 0.3
    q = (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)
    cmd, status = c.step(_obs(0.01, q=q, bearings=None))
    assert status.extra["fault"] == "target not seen"
    assert cmd.rate_frd_rad_s[0] < 0 and abs(cmd.thrust_norm - 0.45) < 1e-12  # rolls back toward level


def test_thrust_saturation_does_not_wind_up():
    c = Controller(CFG)
    c.reset(_obs(0.0, pos=(0.0, 0.0, -6.0)))  # far above: wants to descend hard, then climb back
    t = 0.0
    sat_seen = False
    for _ in range(300):
        t += 0.01
        cmd, s = c.step(_obs(t, pos=(0.0, 0.0, -6.0)))
        assert CFG.limits.thrust_min_norm <= cmd.thrust_norm <= CFG.limits.thrust_max_norm
    # now the vehicle is suddenly far below the goal: the thrust must come off its floor at once
    for _ in range(5):
        t += 0.01
        cmd, s = c.step(_obs(t, pos=(0.0, 0.0, -0.3)))
    assert cmd.thrust_norm > CFG.limits.thrust_min_norm + 0.01
    # and when thrust saturates high, udot is never pushing further out
    c = Controller(CFG.replace(limits={"thrust_max_norm": 0.53}))
    c.reset(_obs(t, pos=(0.0, 0.0, -0.2)))
    for _ in range(200):
        t += 0.01
        cmd, s = c.step(_obs(t, pos=(0.0, 0.0, -0.2)))
        if s.saturation & SAT_THRUST_HIGH:
            sat_seen = True
            assert s.udot_n_s <= 0.0
    assert sat_seen


def test_tilt_limit_cuts_rates_that_tilt_further():
    c = Controller(CFG)
    tilt = math.radians(CFG.limits.max_tilt_deg + 5)
    q = (math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0)  # pitched up past the limit
    c.reset(_obs(0.0, q=q))
    # far north: the law wants even more nose-up pitch rate
    cmd, s = c.step(_obs(0.01, pos=(5.0, 0.0, -2.0), q=q))
    assert cmd.rate_frd_rad_s[1] <= 1e-12


def test_rate_filter_smooths_gyro_noise_in_the_command():
    """control.rate_filter_hz low-passes the measured rates the law and the lead mapping use."""
    import random

    def spread(cfg):
        c = Controller(cfg)
        c.reset(_obs(0.0, pos=CFG.desired.position_m))
        rng = random.Random(3)
        out = []
        for k in range(1, 400):
            rate = (rng.gauss(0, 0.1), rng.gauss(0, 0.1), 0.0)  # PX4-like gyro noise at hover
            cmd, _ = c.step(_obs(0.01 * k, pos=CFG.desired.position_m, rate=rate))
            out.append(cmd.rate_frd_rad_s[0])
        m = sum(out) / len(out)
        return (sum((x - m) ** 2 for x in out) / len(out)) ** 0.5

    raw = spread(CFG)
    filtered = spread(CFG.replace(control={"rate_filter_hz": 5.0}))
    assert filtered < 0.5 * raw


small = st.floats(-3.0, 3.0, allow_nan=False, width=64)


@settings(max_examples=300, deadline=None)
@given(axis=st.tuples(small, small, small), angle=st.floats(0.0, 1.2), rate=st.tuples(small, small, small),
       vel=st.tuples(small, small, small), pos=st.tuples(small, small, st.floats(-5.0, -0.5)),
       hover=st.floats(0.2, 0.8), autopilot=st.sampled_from([None, "px4", "ardupilot"]))
def test_the_wire_gate_passes_every_controller_command_unchanged(axis, angle, rate, vel, pos, hover, autopilot):
    """The controller keeps the gate's float32 margin itself: clamp_to_envelope is a net that
    never has to change what the controller sends (a change is counted as a clamp)."""
    from offboard.safety.envelope import clamp_to_envelope

    cfg = CFG if autopilot is None else load_config(autopilot=autopilot)
    n = math.sqrt(sum(a * a for a in axis))
    if n < 1e-3:
        axis, n = (1.0, 0.0, 0.0), 1.0
    s = math.sin(angle / 2)
    q = (math.cos(angle / 2), s * axis[0] / n, s * axis[1] / n, s * axis[2] / n)
    c = Controller(cfg, hover_thrust_norm=hover)
    c.reset(_obs(0.0, pos=pos, q=q, rate=rate, vel=vel))
    for k in range(1, 4):
        o = _obs(0.01 * k, pos=pos, q=q, rate=rate, vel=vel, bearings=_bearings_body(pos, q, cfg))
        cmd, _ = c.step(o)
        out, changed = clamp_to_envelope(cmd, o, cfg.limits, hover)
        assert not changed, (cmd, out)


def _bearings_body(pos, q, cfg):
    from offboard.frames import quat_to_rot

    R = quat_to_rot(q)
    out = []
    for p in cfg.target.points_m:
        d = [p[i] - pos[i] for i in range(3)]
        b = [R[j] * d[0] + R[3 + j] * d[1] + R[6 + j] * d[2] for j in range(3)]
        r = math.sqrt(sum(x * x for x in b))
        out.append(tuple(x / r for x in b))
    return tuple(out)
