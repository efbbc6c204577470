"""`offboard fly`'s identification against the SITL server over loopback: the autopilot named
by its HEARTBEAT, a wrong --autopilot or --target-system refused before anything is sent."""

from __future__ import annotations

import socket

import pytest

from offboard.cli import main

pytestmark = pytest.mark.realtime


def free_port(kind=socket.SOCK_DGRAM) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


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
