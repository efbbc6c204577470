"""make_baseline: one construction of the baselines from the config (goal, pad model, depth
estimate, taught goal), and the refusals."""

from __future__ import annotations

import math
import types

import pytest

from offboard.baselines.adapter import desired_points_for
from offboard.baselines.factory import CONTROLLERS, ibvs_depth_m, make_baseline
from offboard.config import load_config
from offboard.control.features import desired_bearings_ned

pytestmark = pytest.mark.unit
CFG = load_config(None)


def test_ibvs_goal_and_depth_come_from_the_config():
    law = make_baseline("ibvs", CFG, depth_factor=1.5)
    g = CFG.gains
    assert law.kind == "ibvs" and law.law.p.depth_est_m == pytest.approx(0.75 * (g.depth_min_m + g.depth_max_m))
    want = desired_points_for(CFG.target.points_m, CFG.desired.position_m)
    assert list(law.law.s_star) == pytest.approx([c for p in want for c in p])
    # a bigger marker moves the features out: s* scales with the model
    big = make_baseline("ibvs", CFG, model_points_m=[tuple(2 * c for c in p) for p in CFG.target.points_m])
    assert list(big.law.s_star) == pytest.approx([2 * c for c in law.law.s_star])


def test_taught_goal_at_the_metric_goal_is_the_metric_goal():
    from offboard.vision.pnp import pad_pose

    q = (1.0, 0.0, 0.0, 0.0)
    bearings = tuple(desired_bearings_ned(CFG.target.points_m, CFG.desired.position_m))   # level: NED = FRD
    ib = make_baseline("ibvs", CFG, taught=(bearings, q))
    assert list(ib.law.s_star) == pytest.approx(list(make_baseline("ibvs", CFG).law.s_star))
    pb = make_baseline("pbvs", CFG, solver=pad_pose, taught=(bearings, q))
    assert pb.law.goal_m == pytest.approx(tuple(CFG.desired.position_m), abs=1e-6)


def test_refusals():
    assert CONTROLLERS == ("backstepping", "ibvs", "pbvs")
    with pytest.raises(ValueError, match="unknown baseline"):
        make_baseline("backstepping", CFG)
    with pytest.raises(ValueError, match="PnP solver"):
        make_baseline("pbvs", CFG)
    # under the pad: no features (the config's own validation refuses it too; cfg is only read)
    below = types.SimpleNamespace(target=CFG.target, gains=CFG.gains, desired=types.SimpleNamespace(position_m=(0.0, 0.0, 0.5)))
    with pytest.raises(ValueError, match="horizon"):
        make_baseline("ibvs", below)
    assert math.isfinite(ibvs_depth_m(CFG))
