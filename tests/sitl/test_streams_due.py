"""StreamScheduler.due against the scheduling rules themselves (invariants, not a second copy
of the algorithm): a running stream is due exactly when its next due time has come, comes out
once per call in the order its stream was first scheduled, is next due one interval on (or, when
it fell behind, one interval from now: never a burst), a stopped stream never comes out, and
next_any_us is the earliest next due time."""

from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from sitl.streams import NEVER_US, StreamScheduler

pytestmark = pytest.mark.unit

_rate = st.sampled_from([0, -1, 1000, 2500, 10_000, 33_333, 1_000_000]) | st.integers(1, 50_000)
_step = st.sampled_from([0, 1000, 10_000, 100_000]) | st.integers(0, 3_000_000)


@settings(max_examples=150, deadline=None)
@given(rates=st.dictionaries(st.sampled_from(["HEARTBEAT", "A", "B", "C", "D", "E"]), _rate, max_size=6),
       steps=st.lists(st.tuples(_step, st.none() | st.tuples(st.sampled_from(["A", "F", "HEARTBEAT"]), _rate)),
                      max_size=60))
def test_due_follows_the_scheduling_rules(rates, steps):
    s = StreamScheduler(rates)
    assert all(s.next_us[n] == 0 for n in s.next_us if n == "HEARTBEAT")          # at boot: at once
    assert all(s.next_us[n] == iv for n, iv in rates.items() if n != "HEARTBEAT" and iv > 0)
    t = 0
    for dt, change in steps:
        t += dt
        if change is not None:
            name, iv = change
            s.set_interval(name, iv, t)
            assert s.next_us.get(name) == (t + iv if iv > 0 else None)             # one interval on
        before = dict(s.next_us)
        out = s.due(t)
        want = [n for n, due in before.items() if t >= due]
        assert out == want                                   # exactly the due ones, in schedule order
        for n, due in before.items():
            iv = s.interval_us(n)
            assert iv > 0
            if n in out:
                assert s.next_us[n] == (due + iv if due + iv > t else t + iv)       # never a burst
            else:
                assert s.next_us[n] == due
        assert set(s.next_us) == {n for n, iv in s.rates_us.items() if iv > 0}     # stopped: never due
        assert s.next_any_us == (min(s.next_us.values()) if s.next_us else NEVER_US)
