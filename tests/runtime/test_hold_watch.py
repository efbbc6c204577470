"""The hand-back ends holding, on both flavours, for this law and both baselines, with
RC_CHANNELS as the real ArduCopter SITL sends them (eight channels, RSSI 255, throttle low):
judged here on the simulator's truth, recorded tick by tick for 10 s after the hand-back.
A hold mode made to sink (SimOptions.hold_fault) is caught by the runtime's watch: it switches
to the next holding mode, says so, and the verdict is not 'converged' (exit status 1)."""

from __future__ import annotations

import functools
import math

import pytest

from offboard.baselines.factory import make_baseline
from offboard.config import load_config
from sitl.harness.lockstep import fly_lockstep
from offboard.runtime.machine import MissionParams
from offboard.vision.pnp import pad_pose
from sitl.camera import SimCamera
from sitl.server import SimVehicle

pytestmark = pytest.mark.lockstep
WATCH_S = 10.0
DRIFT_TOL_M = 0.3


@functools.cache
def cfg_for(autopilot: str):
    return load_config(None, autopilot=autopilot)


def fly(autopilot: str, controller: str = "backstepping", handback: str = "hold", **sim_kw):
    cfg = cfg_for(autopilot)
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad, seed=0)
    v = SimVehicle(autopilot, seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), **sim_kw)
    after: list[tuple[float, tuple[float, float, float]]] = []

    def progress(t, mission, metrics):
        if mission.state == "done" and mission.handed_back_mode is not None:
            after.append((v.t_s, v.truth.pos_ned_m))

    law = None if controller == "backstepping" else make_baseline(controller, cfg.baseline_params(), solver=pad_pose)
    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=30.0, handback=handback,
                                           handback_watch_s=WATCH_S),
                     autopilot=autopilot, bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), law=law,
                     max_time_s=90.0, progress=progress, linger_s=WATCH_S)
    return v, r, after


def truth_drift_m(after) -> tuple[float, float]:
    """(largest distance from where the hand-back left it, seconds watched), by truth."""
    t0, p0 = after[0]
    return max(math.dist(p, p0) for _, p in after), after[-1][0] - t0


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("controller", ["backstepping", "ibvs", "pbvs"])
def test_the_default_mission_ends_holding_by_truth(autopilot, controller):
    # the hold after the hand-back is the subject: a baseline trusts the autopilot's estimate and
    # does not converge on PX4's recorded errors (tests/closed_loop/test_laws_on_recorded_errors.py),
    # so it flies the position wander alone; this law flies the flavour's default
    kw = {} if controller == "backstepping" else {"estimate_errors": "position"}
    v, r, after = fly(autopilot, controller, **kw)
    s = r.summary
    drift, watched = truth_drift_m(after)
    print(controller, autopilot, s["outcome"], s["handback_mode"], s["handback_plan"], round(drift, 3))
    assert r.outcome == "converged" and r.exit_status == 0, s["message"]
    assert watched >= WATCH_S - 0.05 and drift < DRIFT_TOL_M
    assert s["hold_failed"] == [] and v.armed and not v.landed
    if autopilot == "ardupilot":
        # the SITL's RC is there, its throttle is not at mid-stick: no LOITER
        assert s["handback_mode"] == "GUIDED" and "outside THR_DZ" in s["handback_plan"]


def test_a_pilot_at_mid_stick_gets_loiter_and_it_holds():
    v, r, after = fly("ardupilot", rc_present=True)
    drift, _ = truth_drift_m(after)
    assert r.outcome == "converged" and r.summary["handback_mode"] == "LOITER" and drift < DRIFT_TOL_M


@pytest.mark.parametrize("autopilot,handback,fault,escalated_to", [
    ("ardupilot", "brake", "BRAKE", "GUIDED"),
    ("px4", "hold", "AUTO.LOITER", "AUTO.LAND"),
])
def test_a_sinking_hold_is_caught_escalated_and_not_converged(autopilot, handback, fault, escalated_to):
    v, r, after = fly(autopilot, handback=handback, hold_fault=fault)
    s = r.summary
    assert r.exit_status == 1 and r.outcome == f"hold-failed:{fault}", s["outcome"]
    assert len(s["hold_failed"]) == 1 and f"hold failed in {fault}: descended" in s["hold_failed"][0]
    assert any(f["kind"] == "hold-failed" for f in s["failsafes"])
    assert s["vehicle_mode_at_end"] == escalated_to
    # caught before it sank far: the descent by truth at the switch stays near the limit
    t_fail = next(f["t_host_s"] for f in s["failsafes"] if f["kind"] == "hold-failed")
    d0 = after[0][1][2]
    sunk = max(p[2] - d0 for t, p in after if t <= t_fail + 0.05)
    assert 0.3 <= sunk < 0.6
    if escalated_to == "GUIDED":   # the next hold holds: the vehicle is still up
        assert v.armed and not v.landed
