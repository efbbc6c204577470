"""`offboard sim` and `offboard sitl` without sharp edges: gains, ports, --json -."""

from __future__ import annotations

import json
import os
import socket

import pytest

from offboard.cli import main
from sitl.harness.commands import ports

BAD_GAINS = "[gains]\nk3 = 60.0\nk4 = 60.0\n"  # fastest mode ~87 1/s: too fast for PX4's rate loop


def _held(proto: str, port: int = 0) -> socket.socket:
    """A socket holding 127.0.0.1:port (0: any free one), as another program would."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM if proto == "udp" else socket.SOCK_STREAM)
    s.bind(("127.0.0.1", port))
    if proto == "tcp":
        s.listen(1)
    return s


@pytest.mark.lockstep
def test_sim_refuses_gains_that_check_gains_rejects_unless_forced(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(BAD_GAINS)
    assert main(["check-gains", "--autopilot", "px4", "--config", str(cfg)]) == 1
    capsys.readouterr()
    assert main(["sim", "--config", str(cfg), "--no-log", "--json", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err
    assert "refusing to fly" in err and "--force" in err
    from offboard.config import load_config
    from offboard.control.gains import check_gains

    fails = check_gains(load_config(str(cfg), autopilot="px4")).failures()
    assert fails and all(line in err for line in fails)  # the checker's own lines
    assert not (tmp_path / "s.json").exists()
    rc = main(["sim", "--config", str(cfg), "--no-log", "--force", "--duration", "1", "--json", str(tmp_path / "f.json")])
    assert "warning: flying gains that check-gains rejects" in capsys.readouterr().err
    assert rc in (0, 1) and json.loads((tmp_path / "f.json").read_text())["outcome"]


@pytest.mark.lockstep
def test_sim_json_dash_is_stdout_and_nothing_else_is(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["sim", "--no-log", "--duration", "3", "--json", "-"]) in (0, 1)
    out, err = capsys.readouterr()
    s = json.loads(out)  # stdout is the JSON alone: the summary lines went to stderr
    assert s["autopilot"] == "px4" and s["link"] == "inprocess"
    assert "outcome:" in err and not (tmp_path / "-").exists()


@pytest.mark.unit
@pytest.mark.parametrize("argv, says", [
    (["sitl", "--port", "0"], "port 0 is out of range"),
    (["sitl", "--port", "99999"], "port 99999 is out of range"),
    (["sitl", "--port", "x1"], "port must be a whole number"),
    (["sitl", "--duration", "-1"], "--duration must be >= 0 s"),
    (["sitl", "--duration", "nan"], "--duration must be >= 0 s"),
    (["sim", "--port", "0"], "port 0 is out of range"),
    (["sim", "--autopilot", "ardupilot", "--ekf-boot", "-1", "--no-log"], "--ekf-boot must be within [0, 600] s"),
])
def test_bad_ports_and_durations_exit_2_naming_them(argv, says, capsys):
    assert main(argv) == 2  # argparse's usage error, as the CLI returns it
    assert says in capsys.readouterr().err


@pytest.mark.unit
def test_udp_layout_port_too_high_for_the_send_port(capsys):
    assert main(["sitl", "--autopilot", "px4", "--port", "65530", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "port 65530 is too high" in err and "65570" in err and "--port 65495" in err


@pytest.mark.realtime
def test_sitl_port_in_use_names_the_port_and_its_holder_and_suggests_port(capsys):
    with _held("tcp") as s:
        port = s.getsockname()[1]
        assert main(["sitl", "--autopilot", "ardupilot", "--port", str(port), "--duration", "0.2"]) == 2
    err = capsys.readouterr().err
    assert f"TCP port {port} (the simulator serves) is in use" in err and "--port" in err
    assert f"by pid {os.getpid()} (" in err  # what holds it, from /proc


@pytest.mark.realtime
def test_default_px4_port_held_means_a_real_px4_sitl_and_sim_says_so(capsys):
    try:
        s = _held("udp", 14580)  # what a running PX4 SITL holds
    except OSError:
        pytest.skip("UDP 14580 is taken on this machine already")
    with s:
        assert main(["sitl", "--autopilot", "px4", "--duration", "0.2"]) == 2
        err = capsys.readouterr().err
        assert "UDP port 14580 (the simulator sends from) is in use" in err
        assert "a PX4 SITL sends from it, so a real SITL is probably running" in err and "--port N" in err
        assert main(["sim", "--link", "udp", "--no-log"]) == 2  # refused before any socket is opened
        err = capsys.readouterr().err
        assert "--link udp is deprecated, it means --link pymavlink" in err and "UDP port 14580" in err


@pytest.mark.realtime
def test_sitl_leaves_a_waiting_client_alone_but_sim_needs_both_ports(capsys):
    with _held("udp") as client:
        port = client.getsockname()[1]
        if ports.in_use("udp", port + 40):
            pytest.skip("the send port is taken")
        assert main(["sim", "--link", "pymavlink", "--port", str(port), "--no-log"]) == 2
        assert f"UDP port {port} (the client listens on) is in use" in capsys.readouterr().err
        assert main(["sitl", "--autopilot", "px4", "--port", str(port), "--duration", "0.3"]) == 0
        out, err = capsys.readouterr()
        assert "a client is already waiting there" in err and "stopped" in out
        assert client.recv(4096)  # and it got the simulator's heartbeat


@pytest.mark.unit
def test_layouts_match_the_servers():
    assert ports.layout("px4", None) == [("udp", 14580, "the simulator sends from"), ("udp", 14540, "the client listens on")]
    assert ports.layout("ardupilot", None) == [("tcp", 5760, "the simulator serves")]
    assert ports.layout("ardupilot", 7000, "udp")[0][1] == 7040


@pytest.mark.lockstep
def test_tune_json_dash_is_stdout_too(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc = main(["tune", "--autopilot", "px4", "--budget", "1", "--duration", "15", "--json", "-"])
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert d["autopilot"] == "px4" and len(d["results"]) == 1 and "[gains]" in err
    assert rc == (0 if d["results"][0]["ok"] else 1) and not (tmp_path / "-").exists()


@pytest.mark.unit
def test_signing_key_is_for_a_socket_link(tmp_path, capsys):
    key = tmp_path / "key"
    key.write_bytes(bytes(range(32)))
    assert main(["sim", "--no-log", "--signing-key", str(key)]) == 2
    assert "--signing-key signs what goes over a socket" in capsys.readouterr().err


@pytest.mark.unit
def test_a_bad_signing_key_file_is_named(tmp_path, capsys):
    bad = tmp_path / "bad"
    bad.write_text("not a key")
    assert main(["sitl", "--signing-key", str(bad), "--duration", "0.1"]) == 2
    assert "bad" in capsys.readouterr().err


@pytest.mark.realtime
def test_sitl_stops_on_sigterm_well_before_its_duration():
    """A service manager's SIGTERM stops `offboard sitl` long before --duration."""
    import signal
    import subprocess
    import sys

    from sitl.harness.loopback import free_port

    port = free_port("udp")
    code = "import sys; from offboard.cli import console_main; sys.exit(console_main())"
    p = subprocess.Popen([sys.executable, "-c", code, "sitl", "--autopilot", "px4", "--port", str(port),
                          "--duration", "60"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        banner = p.stdout.readline()           # printed once the server is up
        assert banner.startswith("sitl px4: sending from UDP"), banner
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=30)   # raises (fails) if it ran on towards the 60 s
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err            # the exit table's "interrupted (Ctrl-C, SIGTERM, SIGHUP)"
    assert "sitl: stopped" in out and "SIGTERM received: stopped" in err
