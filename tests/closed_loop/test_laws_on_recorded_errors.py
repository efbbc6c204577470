"""The laws on the flavours' default estimate errors (recorded: the real SITLs' position,
velocity and heading errors). On PX4 the baselines trust the autopilot's estimate and end the
default mission off the goal, as they did on the real PX4 SIH (PBVS 0.22 m, IBVS 0.64 m from
boot); this law, on its own velocity estimate, converges. On ArduPilot, whose recorded errors
are centimetres, all three converge."""

from __future__ import annotations

import functools

import pytest

from offboard.baselines.factory import make_baseline
from offboard.config import load_config
from offboard.vision.pnp import pad_pose
from sitl.harness.missions import fly_mission

pytestmark = [pytest.mark.lockstep, pytest.mark.xdist_group("recorded-laws")]
BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}
GOAL_TOL_M = 0.05   # the runner's converged: within 5 cm of the goal by truth


@functools.cache
def _fly(autopilot: str, controller: str) -> dict:
    cfg = load_config(autopilot=autopilot)
    law = None if controller == "backstepping" else make_baseline(controller, cfg.baseline_params(), solver=pad_pose)
    return fly_mission(cfg, autopilot, law=law, watch_s=0.0, **BOOT[autopilot]).summary


def test_on_px4_the_baselines_wander_with_the_estimate_and_this_law_converges():
    ours = _fly("px4", "backstepping")
    assert ours["outcome"] == "converged" and ours["final_error_m"] < GOAL_TOL_M, ours["message"]
    for kind in ("ibvs", "pbvs"):
        s = _fly("px4", kind)
        print(kind, s["outcome"], s["final_error_m"])
        assert s["outcome"] != "converged" and s["final_error_m"] > GOAL_TOL_M, (kind, s["final_error_m"])
        assert s["final_error_m"] > 3.0 * ours["final_error_m"]


@pytest.mark.parametrize("controller", ["backstepping", "ibvs", "pbvs"])
def test_on_ardupilot_every_law_converges(controller):
    s = _fly("ardupilot", controller)
    assert s["outcome"] == "converged" and s["final_error_m"] < GOAL_TOL_M, s["message"]
