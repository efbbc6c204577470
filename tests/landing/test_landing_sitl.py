"""Landing on the calibrated SITL flavours, judged by the SITL's truth: on the pad, slowly, no
bounce, disarmed; and each landing failsafe with its fault injected (offboard/runtime/faults.py)
at a chosen height of the descent. The full table: python tools/land_table.py (docs/landing.md)."""

import functools

import pytest

from offboard.config import load_config
from offboard.runtime.descent import Profile
from offboard.runtime.faults import parse_fault
from offboard.runtime.landing import profile_params
from sitl.harness.missions import GRID_STARTS, STANDARD_START, fly_landing

pytestmark = [pytest.mark.lockstep, pytest.mark.xdist_group("landing")]

BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}
PAD_M, SPEED_M_S = 0.05, 0.5      # issue 21: within 5 cm of the pad centre, below 0.5 m/s


@functools.lru_cache(maxsize=None)
def flight(autopilot: str, start=STANDARD_START, faults: tuple = (), land: tuple = (), hover_error: float = 0.0) -> dict:
    cfg = load_config(autopilot=autopilot)
    if land:
        cfg = cfg.replace(land=dict(land))
    return fly_landing(cfg, autopilot, start, hover_error=hover_error,
                       faults=[parse_fault(f) for f in faults], **BOOT[autopilot])


def t_servo_at_height(summary: dict, autopilot: str, height_m: float) -> float:
    """When (s after the servo's engagement) the profile's desired height passes height_m, in a
    flight that went as `summary` did up to then (lockstep: the same flight until the fault)."""
    tr = {t["to"]: t["t_host_s"] for t in summary["transitions"]}
    prof, t = Profile(profile_params(load_config(autopilot=autopilot))), 0.0
    while prof.height_m > height_m:
        prof.advance(0.01)
        t += 0.01
    return round(tr["land"] - tr["servo"] + t, 2)


def assert_on_the_pad(s: dict) -> None:
    assert s["outcome"] == "landed", s["message"]
    assert s["touchdown_error_m"] < PAD_M
    assert 0.0 < s["touchdown_speed_m_s"] < SPEED_M_S
    assert s["bounced"] is False and s["disarmed"] is True
    assert not s["airborne_at_end"]


@pytest.mark.parametrize("autopilot, start, hover", [
    ("px4", STANDARD_START, 0.0),
    ("ardupilot", GRID_STARTS[6], 0.10),     # the farthest start, hover parameter 10 % off
])
def test_lands_on_the_pad(autopilot, start, hover):
    s = flight(autopilot, start, hover_error=hover)
    assert_on_the_pad(s)
    assert s["final_error_m"] < 0.05                       # the servo had converged first
    assert [t["to"] for t in s["transitions"]][-3:] == ["servo", "land", "done"]
    assert s["position_messages"] > 0 and s["landing_blind_t_s"] is not None  # below the view on the estimate


def test_a_touchdown_off_the_pad_is_reported():
    s = flight("ardupilot", GRID_STARTS[6], land=(("off_pad_limit_m", 0.0),), hover_error=0.10)
    assert s["outcome"] == "landed:off-pad"
    assert s["touchdown_error_m"] == flight("ardupilot", GRID_STARTS[6], hover_error=0.10)["touchdown_error_m"]


def test_target_lost_low_continues_on_the_estimate():
    T = t_servo_at_height(flight("px4"), "px4", 0.45)
    s = flight("px4", faults=(f"target-loss@{T}:30",))
    assert s["faults_fired"] == ["target-loss"]
    # blind from 0.45 m the estimate drifts with PX4's recorded velocity error, so the touchdown
    # is judged against the off-pad limit (outcome "landed", not "landed:off-pad"), not the
    # 5 cm a landing that sees the pad down to its view's end must reach
    assert s["outcome"] == "landed", s["message"]
    assert s["touchdown_error_m"] < load_config(autopilot="px4").land.off_pad_limit_m
    assert s["touchdown_speed_m_s"] < SPEED_M_S and not s["bounced"] and s["disarmed"]
    assert s["failsafes"] == []     # below land.lost_height_m a loss is expected, not a failsafe


def test_target_lost_low_can_climb_to_reacquire_and_then_lands():
    T = t_servo_at_height(flight("px4"), "px4", 0.45)
    s = flight("px4", faults=(f"target-loss@{T}:1.5",), land=(("lost_action", "climb"),))
    assert s["landing_climbs"] == 1
    assert [f["action"] for f in s["failsafes"]] == ["climb on the estimate to re-acquire"]
    assert_on_the_pad(s)


def test_target_lost_high_is_the_servos_failsafe():
    T = t_servo_at_height(flight("px4"), "px4", 1.5)
    s = flight("px4", faults=(f"target-loss@{T}:30",))
    assert s["outcome"] == "hold:target-lost"
    assert s["airborne_at_end"] and s["disarmed"] is False


def test_link_lost_while_landing_leaves_it_to_the_autopilot():
    T = t_servo_at_height(flight("px4"), "px4", 1.0)
    s = flight("px4", faults=(f"link-loss@{T}:60",))
    assert s["outcome"] == "aborted:link-lost"
    # as in the servo: the telemetry timeout trips first (level hold), then the link timeout
    assert [f["kind"] for f in s["failsafes"]] == ["telemetry-stale", "link-lost"]
    # nothing of ours flies it: PX4's own offboard-loss failsafe (RTL without RC) does
    assert s["vehicle_mode_at_end"] == "AUTO.RTL"
