"""The hand-back's pilot question (offboard/runtime/hold.py), against ArduPilot's own rules:
RC_Channel::pwm_to_range_dz maps the throttle PWM to 0..1000 and get_pilot_desired_climb_rate
holds height only within THR_DZ of 500. The band's edges are computed here in closed form
from the parameters, and the RC_CHANNELS the real ArduCopter SITL sends without a transmitter
(chancount 8, RSSI 255, throttle 1000 us: ../shared/logs/real-sitl/README.md) must not count."""

from __future__ import annotations

import math

import pytest

from offboard import dialect as d
from offboard.runtime.hold import RcInput, handback_plan, handback_refusal, pilot_on_sticks, rc_param_names

pytestmark = pytest.mark.unit

SITL_NO_TX = RcInput(8, 255, (1500, 1500, 1000, 1500, 1800, 1000, 1000, 1800) + (0,) * 10)


def params(ch=3, lo=1000.0, hi=2000.0, dz=30.0, thr_dz=100.0) -> dict:
    return {"RCMAP_THROTTLE": float(ch), "THR_DZ": thr_dz, f"RC{ch}_MIN": lo, f"RC{ch}_MAX": hi,
            f"RC{ch}_TRIM": 1500.0, f"RC{ch}_DZ": dz}


def rc_with(ch: int, pwm: int, n: int = 8) -> RcInput:
    raw = [1500] * n + [0] * (18 - n)
    raw[ch - 1] = pwm
    return RcInput(n, 255, tuple(raw))


def test_the_real_sitls_rc_without_a_transmitter_is_no_pilot_and_the_hand_back_avoids_loiter():
    ok, why = pilot_on_sticks(SITL_NO_TX, params())
    assert not ok and "1000 us" in why and "descend" in why
    modes, _ = handback_plan(d.ARDUPILOT, "hold", SITL_NO_TX, params())
    assert modes == ("brake", "hold") and "loiter" not in modes


@pytest.mark.parametrize("lo,hi,dz,thr_dz", [(1000, 2000, 30, 100), (1100, 1900, 0, 100), (982, 2006, 30, 250)])
def test_the_hover_band_edges_follow_the_parameters(lo, hi, dz, thr_dz):
    # control_in = 1000 (pwm - (lo + dz)) / (hi - lo - dz); inside when |control_in - 500| <= THR_DZ
    low = lo + dz
    edge_lo = low + (500 - thr_dz) / 1000 * (hi - low)
    edge_hi = low + (500 + thr_dz) / 1000 * (hi - low)
    p = params(lo=lo, hi=hi, dz=dz, thr_dz=thr_dz)
    assert pilot_on_sticks(rc_with(3, math.ceil(edge_lo) + 1), p)[0]
    assert pilot_on_sticks(rc_with(3, math.floor(edge_hi) - 1), p)[0]
    assert not pilot_on_sticks(rc_with(3, math.floor(edge_lo) - 1), p)[0]
    assert not pilot_on_sticks(rc_with(3, math.ceil(edge_hi) + 1), p)[0]


def test_the_throttle_channel_comes_from_rcmap_throttle_not_channel_three():
    raw = list(SITL_NO_TX.raw_us)
    raw[3] = 1500        # channel 4 centred, channel 3 still low
    rc = RcInput(8, 255, tuple(raw))
    assert pilot_on_sticks(rc, params(ch=4))[0]
    assert not pilot_on_sticks(rc, params(ch=3))[0]
    assert handback_plan(d.ARDUPILOT, "hold", rc, params(ch=4))[0] == ("brake", "loiter")


@pytest.mark.parametrize("rc,p,why", [
    (None, params(), "no RC"),
    (RcInput(0, 0, (0,) * 18), params(), "no RC"),
    (RcInput(8, 0, rc_with(3, 1500).raw_us), params(), "RSSI 0"),
    (rc_with(3, 1500), {}, "RCMAP_THROTTLE"),
    (rc_with(3, 1500), {"RCMAP_THROTTLE": 3.0, "THR_DZ": 100.0}, "RC3_MIN"),
    (rc_with(9, 1500, n=8), params(ch=9), "not among"),
])
def test_anything_unknown_is_no_pilot(rc, p, why):
    ok, text = pilot_on_sticks(rc, p)
    assert not ok and why in text


def test_parameters_asked_for_follow_the_channel():
    assert rc_param_names({}) == ("RCMAP_THROTTLE", "THR_DZ")
    assert rc_param_names({"RCMAP_THROTTLE": 2.0})[2:] == ("RC2_MIN", "RC2_MAX", "RC2_TRIM", "RC2_DZ")


def test_px4_holds_without_sticks_and_a_chosen_mode_is_flown_alone():
    assert handback_plan(d.PX4, "hold", None, {})[0] == ("hold",)
    assert handback_plan(d.ARDUPILOT, "brake", SITL_NO_TX, params())[0] == ("brake",)


@pytest.mark.parametrize("mode,dialects,refused", [
    ("loiter", [d.ARDUPILOT], True), ("pilot", [d.PX4], True), ("land", [d.PX4], True),
    ("loiter", [d.PX4, d.ARDUPILOT], True), ("loiter", [d.PX4], False), ("brake", [d.ARDUPILOT], False),
    ("guided", [d.ARDUPILOT], False), ("hold", [d.PX4, d.ARDUPILOT], False), ("nonsense", [d.PX4], True),
])
def test_a_mode_that_cannot_hold_alone_is_refused(mode, dialects, refused):
    why = handback_refusal(mode, dialects)
    assert (why is not None) == refused
    if refused:
        assert mode in why


def test_the_escalation_goes_to_a_mode_that_needs_no_one_then_lands():
    a = d.ARDUPILOT
    assert a.next_hold("loiter") == "brake" and a.next_hold("brake") == "hold" and a.next_hold("hold") == "land"
    assert d.PX4.next_hold("hold") == "land"
    for m in a.hold_escalation[1:]:
        assert m in a.holds_alone
