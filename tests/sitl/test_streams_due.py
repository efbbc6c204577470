"""StreamScheduler.due (one pass, minimum taken along) equals the plain algorithm: advance each
due stream in schedule order, then the earliest next due time over all streams."""

from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from sitl.streams import NEVER_US, StreamScheduler

pytestmark = pytest.mark.unit


def _reference_due(s: StreamScheduler, t_us: int) -> list[str]:
    out = []
    for n, due in list(s.next_us.items()):
        if t_us >= due:
            iv = s.rates_us[n]
            nd = due + iv
            if nd <= t_us:
                nd = t_us + iv
            s.next_us[n] = nd
            out.append(n)
    s.next_any_us = min(s.next_us.values()) if s.next_us else NEVER_US
    return out


_rate = st.sampled_from([0, -1, 1000, 2500, 10_000, 33_333, 1_000_000]) | st.integers(1, 50_000)
_step = st.sampled_from([0, 1000, 10_000, 100_000]) | st.integers(0, 3_000_000)


@settings(max_examples=150, deadline=None)
@given(rates=st.dictionaries(st.sampled_from(["HEARTBEAT", "A", "B", "C", "D", "E"]), _rate, max_size=6),
       steps=st.lists(st.tuples(_step, st.none() | st.tuples(st.sampled_from(["A", "F", "HEARTBEAT"]), _rate)),
                      max_size=60))
def test_due_equals_the_reference(rates, steps):
    a, b = StreamScheduler(rates), StreamScheduler(rates)
    t = 0
    for dt, change in steps:
        t += dt
        if change is not None:
            a.set_interval(*change, t)
            b.set_interval(*change, t)
        assert a.due(t) == _reference_due(b, t)
        assert list(a.next_us.items()) == list(b.next_us.items()) and a.next_any_us == b.next_any_us
