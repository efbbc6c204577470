"""Watchdog and envelope: pure checks, one fault at a time."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st

from offboard.config import load_config
from offboard.safety.envelope import clamp_to_envelope, command_in_envelope
from offboard.safety.watchdog import Watchdog, observation_problem
from offboard.types import Command, Observation

pytestmark = pytest.mark.unit

CFG = load_config(None)
OK = Observation(1.0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_observation_problems_named():
    assert observation_problem(OK) is None
    nan = float("nan")
    cases = {
        "non-finite attitude": Observation(1.0, (nan, 0, 0, 0), (0, 0, 0), (0, 0, 0)),
        "attitude quaternion not unit": Observation(1.0, (2.0, 0, 0, 0), (0, 0, 0), (0, 0, 0)),
        "non-finite body rates": Observation(1.0, (1, 0, 0, 0), (0, math.inf, 0), (0, 0, 0)),
        "body rates out of range": Observation(1.0, (1, 0, 0, 0), (0, 100.0, 0), (0, 0, 0)),
        "non-finite velocity": Observation(1.0, (1, 0, 0, 0), (0, 0, 0), (0, 0, nan)),
        "velocity out of range": Observation(1.0, (1, 0, 0, 0), (0, 0, 0), (0, 0, 500.0)),
        "non-finite bearing": Observation(1.0, (1, 0, 0, 0), (0, 0, 0), (0, 0, 0), bearings_frd=((nan, 0, 1),)),
        "non-finite or negative time stamp": Observation(nan, (1, 0, 0, 0), (0, 0, 0), (0, 0, 0)),
    }
    for reason, obs in cases.items():
        assert observation_problem(obs) == reason
    assert observation_problem("not an observation").startswith("malformed")  # type: ignore[arg-type]


def test_watchdog_order_and_timeouts():
    w = Watchdog(telemetry_timeout_s=0.3, target_timeout_s=0.5, link_timeout_s=1.5)
    w.arm(10.0)
    assert w.check(10.2).problem is None          # armed: ages count from arming
    w.note_rx(10.2)
    w.note_observation(10.2, target_seen=True)
    assert w.check(10.45).problem is None
    w.note_rx(10.6)
    w.note_observation(10.6, target_seen=False)
    assert w.check(10.65).problem is None           # target last seen 0.45 s ago
    assert w.check(10.71).problem == "target-lost"  # 0.51 s
    w.note_rx(10.8)
    w.note_observation(10.8, target_seen=False)
    assert w.check(11.2).problem == "telemetry-stale"
    assert w.check(12.4).problem == "link-lost"
    w.note_dropped("non-finite attitude")
    assert "non-finite attitude" in w.check(11.2).message


finite = st.floats(-50, 50)
anyf = st.one_of(finite, st.just(math.nan), st.just(math.inf), st.just(-math.inf))


@settings(max_examples=300, deadline=None)
@given(wx=anyf, wy=anyf, wz=anyf, th=anyf,
       q=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)))
def test_clamp_always_inside_envelope_and_finite(wx, wy, wz, th, q):
    n = math.sqrt(sum(c * c for c in q))
    obs = Observation(0.0, tuple(c / n for c in q) if n > 1e-3 else (1.0, 0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0))
    out, _ = clamp_to_envelope(Command(0.0, (wx, wy, wz), th), obs, CFG.limits, 0.5)
    assert command_in_envelope(out, CFG.limits)


def test_clamp_removes_rate_that_tilts_further():
    # rolled 40 deg right (limit 35): a further right-roll rate is cut, a roll-back rate is kept
    a = math.radians(40) / 2
    obs = Observation(0.0, (math.cos(a), math.sin(a), 0.0, 0.0), (0, 0, 0), (0, 0, 0))
    out, changed = clamp_to_envelope(Command(0.0, (0.5, 0.0, 0.0), 0.5), obs, CFG.limits, 0.5)
    assert changed and abs(out.rate_frd_rad_s[0]) < 1e-9
    out, changed = clamp_to_envelope(Command(0.0, (-0.5, 0.0, 0.0), 0.5), obs, CFG.limits, 0.5)
    assert not changed and out.rate_frd_rad_s[0] == -0.5
