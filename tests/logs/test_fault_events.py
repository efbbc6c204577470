"""Injected faults are written to the log as they start and end ('fi'), on the vehicle clock,
and the plot draws them where they happened."""

import json

import pytest

from offboard.cli import main
from offboard.logs.plot import series_from_own_log
from offboard.logs.sources import open_log

pytestmark = pytest.mark.lockstep


def test_fault_start_and_end_are_logged_where_they_happened(tmp_path):
    log = tmp_path / "log"
    assert main(["sim", "--fault", "target-loss@3:1", "--log", str(log), "--json", str(tmp_path / "s.json")]) == 0
    rows = [json.loads(line) for line in (log / "flight.jsonl").read_text().splitlines()]
    fi = [r for r in rows if r[0] == "fi"]
    assert [r[3] for r in fi] == ["start", "end"] and all(r[2] == "target-loss@3:1" for r in fi)
    assert fi[0][5] == pytest.approx(3.0, abs=0.02) and fi[1][5] == pytest.approx(4.0, abs=0.02)  # t_servo
    servo = next(r for r in rows if r[0] == "tr" and r[3] == "servo")
    assert fi[0][1] - servo[1] == pytest.approx(3.0, abs=0.05)  # vehicle clock, 3 s into the servo
    fs = next(r for r in rows if r[0] == "fs")
    assert fs[1] - fi[0][1] == pytest.approx(0.5, abs=0.05)  # the target timeout after the fault began
    events = series_from_own_log(open_log(log)).events
    assert [t for t, _k, _x in events] == sorted(t for t, _k, _x in events)
    assert any(k == "fi" and x.endswith("start") and t == pytest.approx(fi[0][1]) for t, k, x in events)
