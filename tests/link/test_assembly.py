"""Sample assembly written once for both links: pairing on vehicle time, the duplicate and
reboot rule, validation, and the two times every observation carries."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st

from offboard.link.assembly import ACCEL_MAX_M_S2, SampleAssembler
from offboard.link.base import LinkStats
from offboard.link.truth import TruthTracker, ned_to_geodetic

pytestmark = pytest.mark.unit
Q = (1.0, 0.0, 0.0, 0.0)
W = (0.1, 0.0, 0.0)


def test_pairing_duplicates_reboot_and_two_times():
    a = SampleAssembler(LinkStats(), vel_max_age_s=0.3, imu_max_age_s=0.05)
    assert a.attitude(10.0, Q, W, 100.0) is None                 # no position/velocity yet
    a.on_posvel(10.0, (1.0, 2.0, 3.0), (0.0, 0.0, -2.0))
    a.on_imu(9.99, (0.0, 0.0, -9.8))
    o = a.attitude(10.02, Q, W, 100.5)
    assert o is not None and (o.t_s, o.t_host_s) == (10.02, 100.5) and o.accel_frd_m_s2 == (0.0, 0.0, -9.8)
    assert a.attitude(10.02, Q, W, 100.6) is None                 # duplicate
    assert a.attitude(10.01, Q, W, 100.6) is None                 # reordered
    o2 = a.attitude(10.1, Q, W, 100.7)
    assert o2 is not None and o2.accel_frd_m_s2 is None           # IMU 0.11 s old: not attached
    assert a.attitude(10.5, Q, W, 101.0) is None                  # velocity 0.5 s old: no observation
    a.on_posvel(0.2, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))            # the autopilot rebooted
    assert a.attitude(0.21, Q, W, 102.0) is not None              # back by > 5 s: accepted
    assert a.stats.samples == 3 and a.stats.samples_dropped == 0


def test_invalid_samples_are_dropped_and_counted():
    a = SampleAssembler(LinkStats())
    assert not a.on_posvel(1.0, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))
    a.on_posvel(1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert a.attitude(1.0, (0.5, 0.0, 0.0, 0.0), W, 1.0) is None and "unit" in a.last_drop_reason
    assert a.attitude(1.01, Q, (100.0, 0.0, 0.0), 1.0) is None and "rates" in a.last_drop_reason
    assert not a.on_imu(1.0, (1e30, 0.0, 0.0)) and a.imu is None
    assert a.stats.samples_dropped == 3


_num = st.one_of(st.floats(-1e3, 1e3), st.integers(-1000, 1000), st.sampled_from([math.nan, math.inf, -math.inf]),
                 st.floats(-1e6, 1e6))
_vec = st.lists(_num, min_size=3, max_size=3).flatmap(lambda v: st.sampled_from([v, tuple(v)]))


@settings(max_examples=150, deadline=None)
@given(t=_num, vel=_vec, pos=_vec, acc=_vec)
def test_estimates_and_imu_samples_are_kept_exactly_when_valid(t, vel, pos, acc):
    """Kept iff every value is finite (the IMU also within ACCEL_MAX_M_S2), stored as floats of
    the same values; lists and tuples alike."""
    a = SampleAssembler(LinkStats())
    fin = all(math.isfinite(x) for x in (t, *vel, *pos))
    assert a.on_posvel(t, vel, pos) is fin
    if fin:
        assert a.posvel == (float(t), tuple(map(float, vel)), tuple(map(float, pos)))
        assert all(type(x) is float for x in (a.posvel[0], *a.posvel[1], *a.posvel[2]))
    else:
        assert a.posvel is None and a.stats.samples_dropped == 1
    ok = all(math.isfinite(x) for x in (t, *acc)) and max(abs(x) for x in acc) <= ACCEL_MAX_M_S2
    assert a.on_imu(t, acc) is ok
    assert a.imu == ((float(t), tuple(map(float, acc))) if ok else None)


@pytest.mark.parametrize("bad", [None, 3.0, (1.0, 2.0), (1.0, 2.0, 3.0, 4.0), ("1", 0.0, 0.0)])
def test_malformed_vectors_are_dropped_not_raised(bad):
    a = SampleAssembler(LinkStats())
    assert a.on_posvel(1.0, bad, (0.0, 0.0, 0.0)) is False and a.on_imu(1.0, bad) is False


@settings(max_examples=100, deadline=None)
@given(ned=st.tuples(*[st.floats(-50, 50)] * 3), vel=st.tuples(*[st.floats(-5, 5)] * 3),
       q=st.builds(lambda d, n: tuple(n * c / math.sqrt(sum(x * x for x in d)) for c in d),
                   st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda d: sum(x * x for x in d) > 0.01),
                   st.floats(0.961, 1.039)),   # any direction, norm within 4 % of one
       lat0=st.floats(-60, 60), lon0=st.floats(-179, 179))
def test_truth_sample_is_the_inverse_of_the_geodesy_and_unit(ned, vel, q, lat0, lon0):
    """Truth built from (lat, lon, alt) = ned_to_geodetic(ned) about the origin is ned again (the
    closed-form inverse), its quaternion the input's direction at unit norm."""
    tr = TruthTracker()
    assert tr.on_origin(int(round(lat0 * 1e7)), int(round(lon0 * 1e7)), 400_000)
    lat, lon, alt = ned_to_geodetic(ned, *tr.origin)
    s = tr._make(2.0, 3.0, lat, lon, alt, vel, q, None)
    assert s is not None and (s.t_s, s.t_host_s) == (2.0, 3.0)
    assert s.pos_ned_m == pytest.approx(ned, abs=1e-6) and s.vel_ned_m_s == vel
    norm = math.sqrt(sum(c * c for c in q))
    assert math.sqrt(sum(c * c for c in s.q_wxyz)) == pytest.approx(1.0, abs=1e-12)
    assert s.q_wxyz == pytest.approx(tuple(c / norm for c in q), abs=1e-12)
    assert tr._make(2.0, 3.0, lat, lon, alt, vel, (2.0, 0.0, 0.0, 0.0), None) is None          # not unit
    assert tr._make(2.0, 3.0, math.nan, lon, alt, vel, q, None) is None and tr.dropped == 2
