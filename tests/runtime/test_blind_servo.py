"""While the target is not seen the servo levels on the law's hover estimate; it never keeps
flying the last body rates (which rolled the vehicle past the tilt limit before)."""

import json
import math

import pytest

from offboard.cli import main
from offboard.frames import quat_to_euler

pytestmark = pytest.mark.lockstep


def test_commands_while_blind_level_the_vehicle(tmp_path):
    log = tmp_path / "log"
    # 0.4 s: shorter than the 0.5 s target timeout, so the servo rides it through
    assert main(["sim", "--fault", "target-loss@1:0.4", "--log", str(log), "--json", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text())["outcome"] == "converged"
    rows = [json.loads(line) for line in (log / "flight.jsonl").read_text().splitlines()]
    start, end = [r[1] for r in rows if r[0] == "fi"]
    att = {r[1]: quat_to_euler(r[2]) for r in rows if r[0] == "o"}
    blind = [r for r in rows if r[0] == "c" and start + 0.05 <= r[1] <= end]
    assert len(blind) > 20
    for r in blind:
        roll, pitch, _ = att[r[1]]
        p, q, _ = r[2]
        # a level hold drives each tilt back toward zero: the rate has the opposite sign (or ~0)
        assert p * roll <= 1e-3 and q * pitch <= 1e-3, (r, roll, pitch)
    peak_blind = max(max(abs(att[r[1]][0]), abs(att[r[1]][1])) for r in blind)
    at_start = max(abs(a) for a in att[min(att, key=lambda t: abs(t - start))][:2])
    assert peak_blind <= at_start + math.radians(3.0)
