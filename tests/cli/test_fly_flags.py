"""`offboard fly`'s identification against the SITL server over loopback: the autopilot named
by its HEARTBEAT, a wrong --autopilot or --target-system refused before anything is sent."""

from __future__ import annotations


import pytest

from offboard.cli import main
from sitl.harness.loopback import free_port

pytestmark = pytest.mark.realtime


@pytest.fixture
def px4_server():
    from sitl.server import serve

    port = free_port()
    server = serve("px4", port=port, start_pos_ned_m=(1.5, -1.0, 0.0))
    yield port, server
    server.stop()


def _fly(port, *extra):
    return main(["fly", "--connect", f"udpin:127.0.0.1:{port}", "--camera", "virtual", "--target-ned", "0,0,0",
                 "--no-log", "--connect-timeout", "3", "--duration", "1", *extra])


def test_a_wrong_autopilot_is_refused_from_the_heartbeat(px4_server, capsys):
    port, server = px4_server
    assert _fly(port, "--autopilot", "ardupilot") == 2
    err = capsys.readouterr().err
    assert "--autopilot ardupilot, but the vehicle's HEARTBEAT says px4" in err
    with server.lock:
        assert not server.sim.armed  # nothing was commanded


def test_another_system_id_is_refused(px4_server, capsys):
    port, _server = px4_server
    assert _fly(port, "--target-system", "7") == 3
    err = capsys.readouterr().err
    assert "7" in err and ("not --target-system 7" in err or "heartbeat" in err)


def test_a_bad_signing_key_file_is_exit_2(tmp_path, capsys):
    key = tmp_path / "k.key"
    key.write_text("not a key")
    rc = main(["fly", "--connect", f"udpin:127.0.0.1:{free_port()}", "--camera", "virtual", "--target-ned", "0,0,0",
               "--no-log", "--signing-key", str(key)])
    err = capsys.readouterr().err
    assert rc == 2 and ("k.key" in err or "signing is not available" in err) and "Traceback" not in err


def test_fly_hands_back_on_sigterm_then_sighup(px4_server, tmp_path):
    """`fly` runs under the runner's signal handlers: SIGTERM (a service manager) hands the
    vehicle back to a hold like Ctrl-C, a second signal does not cut that short, exit 130."""
    import json
    import os
    import signal
    import subprocess
    import sys
    import time

    port, server = px4_server
    log, out = tmp_path / "log", tmp_path / "fly.json"
    p = subprocess.Popen([sys.executable, "-m", "offboard.cli", "fly", "--connect", f"udpin:127.0.0.1:{port}",
                          "--takeoff", "3", "--camera", "virtual", "--target-ned", "0,0,0", "--duration", "60",
                          "--log", str(log), "--json", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while p.poll() is None and time.monotonic() < deadline:
            if (log / "flight.jsonl").exists() and '"engage", "servo"' in (log / "flight.jsonl").read_text():
                break
            time.sleep(0.1)
        assert p.poll() is None, p.communicate()[1].decode()[-2000:]
        time.sleep(0.5)
        p.send_signal(signal.SIGTERM)
        time.sleep(0.05)
        p.send_signal(signal.SIGHUP)
        _stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()
    s = json.loads(out.read_text())
    assert p.returncode == 130, stderr.decode()[-2000:]
    assert s["signal"] == "SIGTERM" and s["outcome"] == "aborted:interrupted"
    with server.lock:
        assert server.sim.mode_name == "AUTO.LOITER" and not server.sim.landed
    assert '"end"' in (log / "flight.jsonl").read_text().splitlines()[-1]


def test_pose_source_truth_without_truth_says_so(px4_server, capsys):
    """A link that cannot receive truth is refused by name; one that can goes on (here to the
    arm check: the vehicle is on the ground and no --takeoff was asked)."""
    port, _server = px4_server
    rc = _fly(port, "--pose-source", "truth")
    cap = capsys.readouterr()
    if "does not receive the simulator's ground truth" in cap.err:
        assert rc == 2 and "--pose-source anchored or estimate" in cap.err
    else:
        assert rc == 3 and "not-armed" in cap.out + cap.err
