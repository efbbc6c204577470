"""`offboard sim --camera images`: render -> detect -> bearings -> law -> MAVLink on every frame,
on both calibrated flavours, in lockstep, from the standard start, with the realistic default
camera (640x480, 90 deg HFOV), 1 px corner noise and the default 100 ms latency at 30 Hz.
One flight per flavour, shared by the assertions; judged by the simulator's truth."""

import json

import pytest

from offboard.cli import main

# one worker for the module: its flights are module fixtures / cached, shared by its tests
pytestmark = [pytest.mark.lockstep, pytest.mark.xdist_group("sim-images")]


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def flight(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param) / "s.json"
    rc = main(["sim", "--autopilot", request.param, "--camera", "images", "--pixel-noise", "1",
               "--no-log", "--json", str(out)])
    return rc, json.loads(out.read_text())


def test_it_converges_within_5_cm_by_the_true_position(flight):
    rc, s = flight
    assert rc == 0, s["message"]
    assert s["outcome"] == "converged" and s["position_source"] == "sim-truth"
    assert s["final_error_m"] < 0.05
    assert s["failsafes"] == []


def test_the_law_flew_on_images_at_the_frame_rate(flight):
    _, s = flight
    im = s["images"]
    assert s["camera"] == "images"
    # ~30 frames/s through the servo: the bearings came from detected images, not a projection
    assert im["frames_used"] > 20 * s["settle_time_s"]
    assert im["errors"] == 0


def test_bad_image_options_are_refused_before_the_flight(tmp_path):
    assert main(["sim", "--camera", "images", "--frame-rate", "0", "--no-log"]) == 2
    assert main(["sim", "--camera", "images", "--calibration", str(tmp_path / "none.yaml"), "--no-log"]) == 2
