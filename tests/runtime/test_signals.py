"""SIGTERM / SIGHUP during a real-time flight do what Ctrl-C does: hand back to a hold and give
the parameters back; a second signal does not cut the hand-back short."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from sitl.harness.loopback import free_port

pytestmark = pytest.mark.realtime


def _servo_started(log) -> bool:
    try:
        text = (log / "flight.jsonl").read_text()
    except OSError:
        return False
    return '"engage", "servo"' in text


def test_sigterm_then_sighup_hand_back_to_hold(tmp_path):
    log, out = tmp_path / "log", tmp_path / "out.json"
    cmd = [sys.executable, "-m", "offboard.cli", "sim", "--link", "udp", "--port", str(free_port()),
           "--duration", "60", "--log", str(log), "--json", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 60.0
        # the transition to servo is in the log as it happens: wait for it, then signal
        while not _servo_started(log) and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert p.poll() is None and _servo_started(log), "the flight never reached servo"
        time.sleep(0.5)
        p.send_signal(signal.SIGTERM)
        time.sleep(0.05)
        p.send_signal(signal.SIGHUP)   # the second signal: the hand-back still finishes
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
    s = json.loads(out.read_text())
    assert s["signal"] == "SIGTERM", stderr.decode()[-2000:]
    assert s["outcome"] == "aborted:interrupted", s["message"]
    assert s["vehicle_mode_at_end"] == "AUTO.LOITER" and s["airborne_at_end"]
    assert sorted(s["params_restored"]) == ["COM_OF_LOSS_T"]
    assert any(f["kind"] == "stop" for f in s["failsafes"])
    text = (log / "flight.jsonl").read_text()
    assert '"handback", "done"' in text and '"end"' in text.splitlines()[-1]
    # the second signal may land after the flight (and its log and JSON) finished: outside the
    # runner the CLI decides (130 with its handler, else the signal's default action)
    assert p.returncode in (1, 130, -signal.SIGHUP)
