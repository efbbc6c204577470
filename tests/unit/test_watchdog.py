"""observation_problem on constructed samples: every reason, every kind of input it accepts
(tuples, lists, arrays; floats, ints, numpy float64) and every kind it refuses (NaN, inf,
bools, strings, wrong lengths, unreadable objects), each bound exactly and one float past it;
and the freshness watchdog's verdicts on a constructed timeline."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from offboard.safety import watchdog
from offboard.safety.watchdog import Watchdog, observation_problem
from offboard.types import Observation

pytestmark = pytest.mark.unit

nan, inf = math.nan, math.inf
GOOD = Observation(2.0, (1.0, 0.0, 0.0, 0.0), (0.1, -0.2, 0.3), (1.0, 2.0, -0.5),
                   ((0.0, 0.0, 1.0), (0.6, 0.0, 0.8)), (3.0, -4.0, -2.0), (0.0, 0.1, -9.8), 2.01)

# field -> (a bad value, the reason), in the order the checks run
BAD = [
    ("t_s", -1.0, "non-finite or negative time stamp"),
    ("q_wxyz", (nan, 0.0, 0.0, 0.0), "non-finite attitude"),
    ("rate_frd_rad_s", (0.0, inf, 0.0), "non-finite body rates"),
    ("vel_ned_m_s", (0.0, 0.0, nan), "non-finite velocity"),
    ("pos_ned_m", (0.0, -inf, 0.0), "bad position"),
    ("accel_frd_m_s2", (nan, 0.0, 0.0), "non-finite acceleration"),
    ("bearings_frd", ((0.0, 0.0, 1.0), (nan, 0.0, 1.0)), "non-finite bearing"),
]


def _with(**kw) -> Observation:
    return dataclasses.replace(GOOD, **kw)


def test_a_good_sample_in_any_container_and_number_type_is_usable():
    assert observation_problem(GOOD) is None
    assert observation_problem(Observation(0.0, (1, 0, 0, 0), (0, 0, 0), (0, 0, 0))) is None   # ints, t = 0
    as_lists = {f.name: [list(b) for b in v] if f.name == "bearings_frd" else list(v)
                for f in dataclasses.fields(GOOD) if isinstance(v := getattr(GOOD, f.name), tuple)}
    assert observation_problem(_with(**as_lists)) is None
    as_arrays = {k: np.asarray(v, dtype=np.float64) for k, v in as_lists.items()}
    assert observation_problem(_with(**as_arrays)) is None
    assert observation_problem(_with(t_s=np.float64(2.0), bearings_frd=())) is None
    assert observation_problem(_with(pos_ned_m=None, accel_frd_m_s2=None, bearings_frd=None)) is None
    assert observation_problem(_with(accel_frd_m_s2=(1e6, -1e6, 0.0))) is None   # no bound on the IMU


@pytest.mark.parametrize("name,bad,reason", BAD)
def test_each_non_finite_field_has_its_reason(name, bad, reason):
    assert observation_problem(_with(**{name: bad})) == reason


def test_the_first_failing_check_gives_the_reason():
    obs = _with(**{name: bad for name, bad, _ in BAD})
    for name, _, reason in BAD:
        assert observation_problem(obs) == reason
        obs = dataclasses.replace(obs, **{name: getattr(GOOD, name)})
    assert observation_problem(obs) is None


@pytest.mark.parametrize("value", [nan, inf, -inf, -1e-300, True, "2.0", None, [2.0]])
def test_time_stamps_that_are_not_a_finite_non_negative_number(value):
    assert observation_problem(_with(t_s=value)) == "non-finite or negative time stamp"


@pytest.mark.parametrize("name,n,reason", [("q_wxyz", 4, "non-finite attitude"), ("rate_frd_rad_s", 3, "non-finite body rates"),
                                           ("vel_ned_m_s", 3, "non-finite velocity"), ("pos_ned_m", 3, "bad position"),
                                           ("accel_frd_m_s2", 3, "non-finite acceleration")])
def test_vectors_of_the_wrong_length_or_with_non_numbers(name, n, reason):
    one = (1.0,) + (0.0,) * (n - 1)
    for v in (one[:-1], one + (0.0,), (), (True,) + one[1:], ("1",) + one[1:], (None,) + one[1:],
              (complex(1, 0),) + one[1:], np.float32(one)):
        assert observation_problem(_with(**{name: v})) == reason, v


@pytest.mark.parametrize("bearing", [(0.0, 1.0), (0.0, 0.0, 1.0, 0.0), (0.0, False, 1.0), ("0", 0.0, 1.0), (inf, 0.0, 0.0)])
def test_bearings_of_the_wrong_length_or_non_finite(bearing):
    assert observation_problem(_with(bearings_frd=((0.0, 0.0, 1.0), bearing))) == "non-finite bearing"


def _one_past(x: float) -> float:
    return math.nextafter(x, math.copysign(inf, x))


@pytest.mark.parametrize("name,bound,reason", [("rate_frd_rad_s", watchdog.MAX_RATE_RAD_S, "body rates out of range"),
                                               ("vel_ned_m_s", watchdog.MAX_SPEED_M_S, "velocity out of range"),
                                               ("pos_ned_m", watchdog.MAX_POS_M, "bad position")])
def test_range_bounds_hold_exactly_on_each_component_and_either_sign(name, bound, reason):
    for i in range(3):
        for edge in (bound, -bound):
            at = [0.0, 0.0, 0.0]
            at[i] = edge
            assert observation_problem(_with(**{name: tuple(at)})) is None
            at[i] = _one_past(edge)
            assert observation_problem(_with(**{name: tuple(at)})) == reason
            at[i] = int(edge) + (1 if edge > 0 else -1)   # ints are range-checked too
            assert observation_problem(_with(**{name: at})) == reason


@pytest.mark.parametrize("name,reason,tol", [("q_wxyz", "attitude quaternion not unit", watchdog.QUAT_NORM_TOL),
                                             ("bearings_frd", "bearing not unit", watchdog.MAX_BEARING_NORM_ERR)])
def test_unit_norms_hold_to_their_tolerance(name, reason, tol):
    def sample(norm: float) -> Observation:
        c = norm / math.sqrt(2.0)
        v = (c, 0.0, c, 0.0) if name == "q_wxyz" else ((0.0, 0.0, 1.0), (c, 0.0, c))
        return _with(**{name: v})
    for k in (1.0 - 0.9 * tol, 1.0 + 0.9 * tol):
        assert observation_problem(sample(k)) is None
    for k in (1.0 - 1.1 * tol, 1.0 + 1.1 * tol, 0.0, 3.0):
        assert observation_problem(sample(k)) == reason


class _Unreadable:
    t_s = 1.0
    q_wxyz = (1.0, 0.0, 0.0, 0.0)

    @property
    def rate_frd_rad_s(self):
        raise RuntimeError("decoder fault")


@pytest.mark.parametrize("obs,exc", [
    (None, "AttributeError"), (object(), "AttributeError"), (3, "AttributeError"), (_Unreadable(), "RuntimeError"),
    (_with(q_wxyz=None), "TypeError"), (_with(vel_ned_m_s=7.0), "TypeError"),
    (_with(bearings_frd=3), "TypeError"), (_with(bearings_frd=({0.0, 1.0, 2.0},)), "TypeError"),
    (_with(q_wxyz=(10 ** 400, 0, 0, 0)), "OverflowError"),
])
def test_objects_that_cannot_be_read_are_malformed_never_an_exception(obs, exc):
    assert observation_problem(obs) == f"malformed sample ({exc})"


# ------------------------------------------------------------------ freshness


def test_a_watchdog_never_armed_and_never_fed_says_link_lost():
    v = Watchdog().check(0.0)
    assert v.problem == "link-lost" and "inf" in v.message


def test_inputs_older_than_arming_count_from_arming():
    w = Watchdog(telemetry_timeout_s=0.3, target_timeout_s=0.5, link_timeout_s=1.5)
    w.note_rx(0.0)
    w.note_observation(0.0, target_seen=True)
    w.arm(100.0)
    assert w.check(100.29).problem is None
    assert w.check(100.31).problem == "telemetry-stale"
    assert w.check(101.6).problem == "link-lost"


def test_each_timeout_is_exceeded_not_reached_and_the_worst_wins():
    w = Watchdog(telemetry_timeout_s=0.25, target_timeout_s=0.5, link_timeout_s=1.0)
    w.arm(0.0)
    w.note_rx(0.0)
    w.note_observation(0.0, target_seen=True)
    assert w.check(0.25).problem is None                 # an age equal to a timeout is fresh
    w.note_observation(0.375, target_seen=False)
    w.note_rx(0.375)
    assert w.check(0.5).problem is None
    assert w.check(0.5 + 1e-9).problem == "target-lost"
    assert w.check(0.625).message == "target not seen for 0.62 s (limit 0.5 s)"
    assert w.check(0.625 + 1e-9).problem == "telemetry-stale"   # stale telemetry explains the target
    assert w.check(1.375 + 1e-9).problem == "link-lost"         # a dead link explains both
    w.note_dropped("non-finite velocity")
    w.note_dropped("bad position")
    assert w.check(0.7).message.endswith("2 bad samples dropped, last: bad position")
    assert w.dropped == 2 and w.last_drop_reason == "bad position"
