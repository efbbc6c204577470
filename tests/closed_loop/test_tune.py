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


def test_tune_fits_the_disturbance_rate_to_each_candidate():
    """With the disturbance estimate on (the default), a candidate whose gains pass the margin rule
    flies with a disturbance rate under its own bound instead of being rejected for the rate: as
    many of the grid's first candidates pass as with the estimate off, each with a rate that the
    checker accepts and that is never above the configured one (or, where no rate keeps L_a' < 0
    with those gains, without the estimate)."""
    import random

    from sitl.harness.commands.tune import checked, candidates

    base = load_config(autopilot="px4")
    off = base.replace(estimator={"disturbance": False})
    cands = candidates(off, random.Random(0))[:40]
    passing_off = sum(check_gains(off.replace(gains=c["gains"], control=c["control"])).ok for c in cands)
    fitted = [checked(base.replace(gains=c["gains"], control=c["control"])) for c in cands]
    assert sum(rep.ok for _, rep, _ in fitted) == passing_off >= 2
    for cfg, rep, est in fitted:
        assert rep.adaptation_ok
        assert cfg.estimator.disturbance_rate <= base.estimator.disturbance_rate
        if "disturbance_rate" in est:
            assert 0.0 < est["disturbance_rate"] < min(rep.disturbance_rate_lyapunov, rep.disturbance_rate_timescale)
        elif est:   # no rate satisfies L_a' < 0 for these gains: the estimate is switched off, not faked
            assert est == {"disturbance": False} and rep.disturbance_rate is None
