"""make_baseline: one construction of the baselines from their typed parameters, as the config
builds them (goal, pad model, depth estimate, taught goal), and the refusals."""

from __future__ import annotations

import dataclasses
import math

import pytest

from offboard.baselines.adapter import desired_points_for
from offboard.baselines.factory import CONTROLLERS, ibvs_depth_m, make_baseline
from offboard.config import load_config
from offboard.control.features import desired_bearings_ned

pytestmark = pytest.mark.unit
CFG = load_config(None)
PARAMS = CFG.baseline_params()


def test_ibvs_goal_and_depth_come_from_the_config():
    law = make_baseline("ibvs", PARAMS, depth_factor=1.5)
    g = CFG.gains
    assert law.kind == "ibvs" and law.law.p.depth_est_m == pytest.approx(0.75 * (g.depth_min_m + g.depth_max_m))
    want = desired_points_for(CFG.target.points_m, CFG.desired.position_m)
    assert list(law.law.s_star) == pytest.approx([c for p in want for c in p])
    # a bigger marker moves the features out: s* scales with the model
    big = make_baseline("ibvs", PARAMS, model_points_m=[tuple(2 * c for c in p) for p in CFG.target.points_m])
    assert list(big.law.s_star) == pytest.approx([2 * c for c in law.law.s_star])


def test_taught_goal_at_the_metric_goal_is_the_metric_goal():
    from offboard.vision.pnp import pad_pose

    q = (1.0, 0.0, 0.0, 0.0)
    bearings = tuple(desired_bearings_ned(CFG.target.points_m, CFG.desired.position_m))   # level: NED = FRD
    ib = make_baseline("ibvs", PARAMS, taught=(bearings, q))
    assert list(ib.law.s_star) == pytest.approx(list(make_baseline("ibvs", PARAMS).law.s_star))
    pb = make_baseline("pbvs", PARAMS, solver=pad_pose, taught=(bearings, q))
    assert pb.law.goal_m == pytest.approx(tuple(CFG.desired.position_m), abs=1e-6)


def test_refusals():
    assert CONTROLLERS == ("backstepping", "ibvs", "pbvs")
    with pytest.raises(ValueError, match="unknown baseline"):
        make_baseline("backstepping", PARAMS)
    with pytest.raises(ValueError, match="PnP solver"):
        make_baseline("pbvs", PARAMS)
    # under the pad: no features (the config's own validation refuses such a goal too)
    below = dataclasses.replace(PARAMS, desired_pos_ned_m=(0.0, 0.0, 0.5))
    with pytest.raises(ValueError, match="horizon"):
        make_baseline("ibvs", below)
    assert math.isfinite(ibvs_depth_m(PARAMS))


def test_the_config_builds_the_baselines_parameters():
    """Config.baseline_params carries the pad model, the goal and the depth bounds of that
    config (the campaign perturbs the bounds through cfg.replace)."""
    cfg = CFG.replace(gains={"depth_min_m": 1.0, "depth_max_m": 3.0}, desired={"position_m": [0.2, -0.1, -2.5]})
    p = cfg.baseline_params()
    assert p.desired_pos_ned_m == (0.2, -0.1, -2.5)
    assert p.model_points_ned_m == tuple(tuple(q) for q in CFG.target.points_m)
    assert ibvs_depth_m(p) == pytest.approx(2.0) and ibvs_depth_m(p, 1.5) == pytest.approx(3.0)
