"""Sample assembly written once for both links: pairing on vehicle time, the duplicate and
reboot rule, validation, and the two times every observation carries."""

from __future__ import annotations

import math

import pytest

from offboard.link.assembly import SampleAssembler
from offboard.link.base import LinkStats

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
