"""The driver's observation: the newest sample of a read, the camera's bearings attached (a
camera fault counted as 'not seen'), the arrival time filled in only where it is missing."""

from __future__ import annotations

import dataclasses
import math

import pytest

from offboard.runtime.driver import Driver
from offboard.types import Observation

pytestmark = pytest.mark.unit

BEARINGS = ((0.0, 0.0, 1.0), (0.6, 0.0, 0.8))


class _Link:
    def __init__(self, obs):
        self.obs = obs

    def poll(self, now_s):
        return list(self.obs)


@dataclasses.dataclass(frozen=True, slots=True)
class _Tagged(Observation):
    tag: str = "x"


def _obs(t, t_host=None, cls=Observation):
    """A sample that already carries bearings (a link's own camera): the driver's camera replaces them."""
    return cls(t, (1.0, 0.0, 0.0, 0.0), (0.1, 0.2, 0.3), (0.4, 0.5, 0.6), ((1.0, 0.0, 0.0),), (1.0, 2.0, 3.0),
               (0.0, 0.0, -9.8), t_host)


@pytest.mark.parametrize("cls", [Observation, _Tagged])
@pytest.mark.parametrize("t_host", [None, 3.5])
@pytest.mark.parametrize("camera", [None, "sees", "raises", "lost"])
def test_the_newest_sample_with_bearings_and_arrival_time(cls, t_host, camera):
    def cam(obs):
        assert obs.t_s == 1.0   # the newest of the read
        if camera == "raises":
            raise ValueError("camera fault")
        return BEARINGS if camera == "sees" else None
    older, newest = _obs(0.5, None, cls), _obs(1.0, t_host, cls)
    d = Driver(None, _Link([older, newest]), None if camera is None else cam)
    assert d.poll(7.0)
    got = d.pending_obs
    assert type(got) is cls
    assert got.bearings_frd == {None: newest.bearings_frd, "sees": BEARINGS}.get(camera)
    assert got.t_host_s == (7.0 if t_host is None else t_host)
    assert (got.t_s, got.q_wxyz, got.rate_frd_rad_s, got.vel_ned_m_s, got.pos_ned_m, got.accel_frd_m_s2) == \
        (1.0, newest.q_wxyz, newest.rate_frd_rad_s, newest.vel_ned_m_s, newest.pos_ned_m, newest.accel_frd_m_s2)
    if cls is _Tagged:
        assert got.tag == "x"
    assert d.bearing_errors == (1 if camera == "raises" else 0)


def test_after_a_stall_the_specific_force_is_the_mean_of_the_read():
    """Several samples in one read (a stall): the newest wins, but its specific force is the
    mean of the read's finite samples (a NaN one is left out), not the newest alone."""
    older = dataclasses.replace(_obs(0.5), accel_frd_m_s2=(0.2, 0.0, -9.6))
    broken = dataclasses.replace(_obs(0.7), accel_frd_m_s2=(math.nan, 0.0, -9.8))
    d = Driver(None, _Link([older, broken, _obs(1.0)]), None)
    assert d.poll(7.0)
    got = d.pending_obs
    assert got.t_s == 1.0 and got.accel_frd_m_s2 == pytest.approx((0.1, 0.0, -9.7))


def test_a_sample_needing_nothing_is_passed_on_as_it_is():
    o = _obs(1.0, 2.0)
    d = Driver(None, _Link([o]), None)
    assert d.poll(7.0) and d.pending_obs is o


def test_an_empty_read_keeps_what_is_pending():
    d = Driver(None, _Link([]), None)
    assert not d.poll(1.0) and d.pending_obs is None
