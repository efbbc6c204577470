"""Round trip through the real runtime: an `offboard sim` flight, replayed, reproduces every
command bit for bit (including a re-engagement-free target-loss hold)."""

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.lockstep  # `offboard sim` in-process, lockstep


@pytest.mark.parametrize("autopilot, extra", [("px4", ["--fault", "target-loss@8:1"]), ("ardupilot", [])])
def test_offboard_sim_log_replays_exactly(tmp_path, autopilot, extra):
    log = tmp_path / "log"
    sim = subprocess.run([sys.executable, "-m", "offboard.cli", "sim", "--autopilot", autopilot, "--log", str(log),
                          "--json", str(tmp_path / "sim.json"), *extra], capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stdout + sim.stderr
    assert (log / "flight.jsonl").exists() and (log / "mavlink.tlog").stat().st_size > 10000
    rep = subprocess.run([sys.executable, "-m", "offboard.cli", "replay", str(log), "--json", str(tmp_path / "r.json")],
                         capture_output=True, text=True, timeout=300)
    assert rep.returncode == 0, rep.stdout + rep.stderr
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["commands_compared"] > 500
    assert r["mismatches"] == 0 and r["max_abs_difference"] == 0.0
    # and the .tlog of the same flight reads back as observations
    rep2 = subprocess.run([sys.executable, "-m", "offboard.cli", "replay", str(log / "mavlink.tlog"), "--camera", "virtual",
                           "--target-ned", "0,0,0", "--json", str(tmp_path / "t.json")], capture_output=True, text=True, timeout=300)
    t = json.loads((tmp_path / "t.json").read_text())
    assert t["samples"] > 1000, rep2.stdout + rep2.stderr
    # a standard tlog: mavutil reads it, stamps are Unix time and never go backwards
    import time

    from pymavlink import mavutil

    mlog = mavutil.mavlink_connection(str(log / "mavlink.tlog"))
    stamps = []
    while (m := mlog.recv_match()) is not None:
        stamps.append(m._timestamp)
    assert len(stamps) > 3000
    assert abs(stamps[0] - time.time()) < 3600 and all(b >= a for a, b in zip(stamps, stamps[1:]))
