"""offboard tune proposes only gains that pass the gain checker, as a usable config fragment."""

import subprocess
import sys
import tomllib

import pytest

from offboard.config import load_config
from offboard.control.gains import check_gains

pytestmark = pytest.mark.lockstep


@pytest.mark.slow  # a campaign: 3 candidates x 3 flights (`offboard tune --json -` flies in the fast tier)
def test_tune_prints_a_fragment_that_passes_the_checker(tmp_path):
    out = tmp_path / "tune.json"
    r = subprocess.run([sys.executable, "-m", "offboard.cli", "tune", "--autopilot", "ardupilot", "--budget", "3",
                        "--duration", "20", "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    fragment = tomllib.loads(r.stdout)
    cfg = load_config(autopilot="ardupilot").replace(gains=fragment["gains"])
    assert check_gains(cfg).ok
    assert "rejected by the gain checker" in r.stdout
    import json

    res = json.loads(out.read_text())["results"]
    assert len(res) == 3 and all(x["fastest_mode_1_s"] > 0 for x in res)
    # the winner is the fastest worst-case settle among those within limits
    best = min((x for x in res if x["ok"]), key=lambda x: x["worst_settle_s"])
    assert best["gains"] == fragment["gains"]


def test_tune_rejects_a_bad_budget():
    r = subprocess.run([sys.executable, "-m", "offboard.cli", "tune", "--autopilot", "px4", "--budget", "0"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--budget" in r.stderr
