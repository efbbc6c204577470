"""Target leaves the image (issue 10 item 6): hold and re-acquire. On rendered images from a
start where the target centre begins 10 px from the image corner, the camera stops delivering
2 s after engagement: the target-lost failsafe holds level in offboard; when frames come back
within the re-acquire window the servo re-engages (the controller reset, logged so that replay
reproduces every command) and converges. A camera
that stays away longer than the window still ends in hold:target-lost. (Re-acquire off, the
default: tests/vision/test_closed_loop_images.py's camera stop ends in the hold at once.)"""

import math

import pytest

from offboard.config import load_config
from offboard.runtime.machine import MissionParams
from offboard.vision.render import RenderOptions
from offboard.vision.rendered import ImagesOptions, rendered_camera
from sitl.harness.lockstep import fly_lockstep
from sitl.server import SimVehicle

# one worker for the module: its flights are module fixtures / cached, shared by its tests
pytestmark = [pytest.mark.lockstep, pytest.mark.xdist_group("images-reacquire")]
EDGE_START = (2.5, 1.8, -2.5)   # the target centre 10 px from the image corner at 2.5 m


def fly(stop_after_s, resume_after_s, reacquire_max=2, window_s=3.0, autopilot="px4", duration_s=30.0):
    cfg = load_config(autopilot=autopilot)
    v = SimVehicle(autopilot, seed=0, start_pos_ned_m=(EDGE_START[0], EDGE_START[1], 0.0))
    cam = rendered_camera(cfg, lambda: v.truth, ImagesOptions(corner_noise_px=1.0,
                                                              render=RenderOptions(noise_gray=4.0, blur_px=0.6, seed=1)))
    engagements = []

    def progress(_t, m, _met):
        if m.engaged_s is not None and cam.frames.stop_at_s is None:  # the camera fault, timed from engagement
            cam.frames.stop_at_s = m.engaged_s + stop_after_s
            cam.frames.resume_at_s = None if resume_after_s is None else m.engaged_s + resume_after_s
        if m.engaged_s is not None and (not engagements or engagements[-1] != m.engaged_s):
            engagements.append(m.engaged_s)

    params = MissionParams(takeoff_alt_m=-EDGE_START[2], servo_duration_s=duration_s, reacquire_max=reacquire_max,
                           reacquire_window_s=window_s)
    res = fly_lockstep(v, cfg, params, autopilot=autopilot, camera=cam, progress=progress,
                       max_time_s=duration_s + 120.0)
    return res, engagements, cam


@pytest.fixture(scope="module")
def comeback():
    return fly(stop_after_s=2.0, resume_after_s=3.5)


def test_a_camera_that_comes_back_within_the_window_is_reacquired_and_converges(comeback):
    res, engagements, cam = comeback
    s = res.summary
    assert [f["kind"] for f in s["failsafes"]] == ["target-lost"]  # one loss, no hand-back failsafe
    assert s["failsafes"][0]["action"].startswith("level hold, re-acquire")
    assert s["reacquires"] == 1 and len(engagements) == 2          # a new engagement
    assert s["outcome"] == "converged" and s["position_source"] == "sim-truth", s["message"]
    assert s["final_error_m"] < 0.05
    assert cam.frames_lost > 0 or cam.ticks_coasted > 0            # the edge start did hide markers


def test_the_hold_while_lost_stays_in_offboard_and_re_engages_from_engage(comeback):
    res, _, _ = comeback
    path = [(str(t.src), str(t.dst)) for t in res.mission.transitions]
    i = path.index(("servo", "engage"))
    assert path[i + 1] == ("engage", "servo")   # straight back to the servo, no hand-back between


def test_a_camera_away_longer_than_the_window_ends_in_the_target_lost_hold():
    res, engagements, _ = fly(stop_after_s=2.0, resume_after_s=2.0 + 5.0, window_s=1.5, duration_s=15.0)
    s = res.summary
    assert s["outcome"] == "hold:target-lost", s["message"]
    assert s["reacquires"] == 0 and len(engagements) == 1
    kinds = [(f["kind"], f["action"].split(",")[0]) for f in s["failsafes"]]
    assert kinds == [("target-lost", "level hold"), ("target-lost", "level hold")]
    t_lost, t_gone = (f["t_s"] for f in s["failsafes"])
    assert math.isclose(t_gone - t_lost, 1.5, abs_tol=0.05)   # the window, then the hand-back
    assert s["handback_mode"] is not None


def test_sim_reacquire_after_a_target_loss_fault_is_safe_and_replays_exactly(tmp_path):
    """`sim --fault target-loss@3:1 --reacquire 1` (points camera): the 1 s loss trips the
    0.5 s target timeout, the target is back within the 3 s window: re-engaged, converged,
    judged safe (with re-acquire on, the designed outcome of a loss shorter than timeout +
    window is to converge); the log replays with 0 mismatches across the controller reset."""
    import json

    from offboard.cli import main

    log, out = tmp_path / "log", tmp_path / "s.json"
    assert main(["sim", "--fault", "target-loss@3:1", "--reacquire", "1", "--log", str(log), "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["outcome"] == "converged" and s["reacquires"] == 1 and s["safe_state"] is True
    assert main(["replay", str(log), "--json", str(tmp_path / "r.json")]) == 0
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["resets"] == 2 and r["commands_compared"] > 500 and r["mismatches"] == 0
