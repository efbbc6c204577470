"""Teach by showing on the simulator, in lockstep: take off to a pose, hover,
record the bearings the camera pipeline sees there with the attitude of the same moment, write
the [desired] fragment (nothing is sent to the vehicle); then the servo, flown with that
fragment from the standard start, brings the vehicle back to where it was taught."""

import math
import tomllib

import pytest

from offboard.cli import main
from offboard.config import load_config
from offboard.runtime.machine import MissionParams
from offboard.vision.rendered import ImagesOptions, rendered_camera
from sitl.harness.lockstep import fly_lockstep
from sitl.server import SimVehicle

# one worker for the module: its flights are module fixtures / cached, shared by its tests
pytestmark = [pytest.mark.lockstep, pytest.mark.xdist_group("images-teach")]
SHOWN = (0.4, -0.3, -2.5)


@pytest.fixture(scope="module")
def taught():
    """A teach-mode mission on rendered images at SHOWN; the truth while it recorded."""
    from offboard.commands.fly_images import write_taught

    cfg = load_config(autopilot="px4")
    v = SimVehicle("px4", seed=0, start_pos_ned_m=(SHOWN[0], SHOWN[1], 0.0))
    cam = rendered_camera(cfg, lambda: v.truth, ImagesOptions(corner_noise_px=1.0))
    truths = []

    def progress(_t, m, _met):
        if m.taught and (not truths or truths[-1][0] != m.taught[-1].t_s):
            truths.append((m.taught[-1].t_s, v.truth.pos_ned_m))

    res = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=-SHOWN[2], teach_s=1.0), autopilot="px4",
                       camera=cam, progress=progress, max_time_s=60.0)
    s = dict(res.summary)
    import tempfile
    from pathlib import Path

    out = Path(tempfile.mkdtemp()) / "taught.toml"
    assert write_taught(str(out), res.mission, cfg, s, "test")
    mean_truth = tuple(sum(p[i] for _, p in truths) / len(truths) for i in range(3))
    return s, tomllib.loads(out.read_text())["desired"], mean_truth


def test_teach_records_where_it_hovered_and_sends_nothing(taught):
    s, desired, mean_truth = taught
    assert s["outcome"] == "done:taught" and s["setpoints_sent"] == 0
    assert s["taught_samples"] >= 50  # a second of samples at the telemetry rate
    assert math.dist(desired["position_m"], mean_truth) < 0.02   # the true hover, within 2 cm
    assert len(desired["bearings_ned"]) == 4


def test_the_servo_returns_to_the_taught_pose(taught, tmp_path):
    _, desired, mean_truth = taught
    cfg = tmp_path / "taught.toml"
    cfg.write_text("[desired]\nposition_m = [%s]\n" % ", ".join(f"{x:.4f}" for x in desired["position_m"]))
    out = tmp_path / "s.json"
    # the return flight on the projection camera (fast): the taught goal is what is tested
    assert main(["sim", "--config", str(cfg), "--no-log", "--json", str(out)]) == 0
    import json

    s = json.loads(out.read_text())
    assert s["outcome"] == "converged" and s["final_error_m"] < 0.05   # by truth, to the taught goal
    assert s["position_source"] == "sim-truth"


def test_teach_sim_command_prints_the_fragment(capsys):
    """`offboard teach --sim N,E,D`: stdout is the fragment alone (the flight's lines go to stderr)."""
    capsys.readouterr()
    assert main(["teach", "--sim", "1.0,0.5,-3.0"]) == 0
    d = tomllib.loads(capsys.readouterr().out)["desired"]
    assert math.dist(d["position_m"][:2], (1.0, 0.5)) < 0.05 and abs(d["position_m"][2] + 3.0) < 0.2
    assert main(["teach", "--sim", "1,nope,-3"]) == 2


def test_teach_sim_without_the_harness_names_the_command_to_use():
    """The product's own `teach` (no simulator harness registered) refuses --sim with the
    `offboard sim` command that teaches the same way."""
    import argparse

    from offboard.commands import teach as product_teach
    from offboard.errors import ConfigError

    p = argparse.ArgumentParser()
    product_teach.add_arguments(p)
    with pytest.raises(ConfigError, match=r"offboard sim --camera images --start N,E,D --teach OUT\.toml"):
        product_teach.run(p.parse_args(["--sim", "1.0,0.5,-3.0"]))
