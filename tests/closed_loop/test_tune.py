"""offboard tune proposes only gains that pass the gain checker, as a usable config fragment."""

import subprocess
import sys
import tomllib

import pytest

from offboard.config import load_config
from offboard.control.gains import check_gains

pytestmark = pytest.mark.lockstep


@pytest.mark.slow  # a campaign: candidates x 3 flights through the command (`tune --json -` flies in the fast tier)
def test_tune_prints_a_fragment_that_passes_the_checker(tmp_path):
    out = tmp_path / "tune.json"
    r = subprocess.run([sys.executable, "-m", "offboard.cli", "tune", "--autopilot", "ardupilot", "--budget", "2",
                        "--duration", "20", "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    fragment = tomllib.loads(r.stdout)
    cfg = load_config(autopilot="ardupilot").replace(gains=fragment["gains"])
    assert check_gains(cfg).ok
    assert "rejected by the gain checker" in r.stdout
    import json

    res = json.loads(out.read_text())["results"]
    assert len(res) == 2 and all(x["fastest_mode_1_s"] > 0 for x in res)
    # the winner is the fastest worst-case settle among those within limits, lead_s included
    best = min((x for x in res if x["ok"]), key=lambda x: x["worst_settle_s"])
    assert best["gains"] == fragment["gains"] and best["control"] == fragment["control"]
    assert check_gains(cfg.replace(control=fragment["control"])).ok


def test_tune_grid_searches_k1_k3_k4_apart_and_lead_and_many_pass_the_px4_rule():
    """The grid around the preset: k1 down to 0.6, k3 != k4, lead_s about the preset's; on PX4
    the old grid (k3 = k4, k1 >= 0.7, no lead_s) had 1 of 145 candidates passing the margin rule."""
    import random

    from sitl.harness.commands.tune import candidates

    # the gains against the margin rule: the disturbance term's rate bound (on by default) is a
    # separate check the grid does not search
    base = load_config(autopilot="px4").replace(estimator={"disturbance": False})
    cands = candidates(base, random.Random(0))
    assert len(cands) > 1000
    assert any(c["gains"]["k3"] != c["gains"]["k4"] for c in cands)
    assert {c["gains"]["k1"] for c in cands} >= {0.6, 0.7, 0.8}
    assert len({c["control"]["lead_s"] for c in cands}) >= 4
    passing = sum(check_gains(base.replace(gains=c["gains"], control=c["control"])).ok for c in cands[:40])
    assert passing >= 2


def test_tune_rejects_a_bad_budget():
    r = subprocess.run([sys.executable, "-m", "offboard.cli", "tune", "--autopilot", "px4", "--budget", "0"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--budget" in r.stderr
