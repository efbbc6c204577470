"""The exit-code table of offboard/cli.py, for the inputs users really give replay and plot:
missing, empty, truncated, corrupt, folders. A clear message and never a traceback."""

import shutil

import pytest

from offboard.cli import main

pytestmark = pytest.mark.unit


def _run(capsys, *argv):
    rc = main(list(argv))
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err + cap.out
    return rc, cap.err


@pytest.mark.parametrize("cmd", ["replay", "plot"])
def test_missing_file_is_exit_2(cmd, tmp_path, capsys):
    rc, err = _run(capsys, cmd, str(tmp_path / "nope.tlog"))
    assert rc == 2 and "no such file or folder" in err


@pytest.mark.parametrize("cmd", ["replay", "plot"])
@pytest.mark.parametrize("name", ["empty.tlog", "empty.ulg", "flight.jsonl", "noext"])
def test_empty_file_says_file_is_empty(cmd, name, tmp_path, capsys):
    (tmp_path / name).write_bytes(b"")
    rc, err = _run(capsys, cmd, str(tmp_path / name))
    assert rc == 2 and "file is empty" in err and "b''" not in err


@pytest.mark.parametrize("cmd", ["replay", "plot"])
def test_log_folder_with_an_empty_flight_file(cmd, tmp_path, capsys):
    (tmp_path / "log").mkdir()
    (tmp_path / "log" / "flight.jsonl").write_bytes(b"")
    rc, err = _run(capsys, cmd, str(tmp_path / "log"))
    assert rc == 2 and "file is empty" in err


@pytest.mark.parametrize("cmd", ["replay", "plot"])
def test_folder_without_a_log_names_what_it_holds(cmd, tmp_path, capsys, flight):
    shutil.copy(flight / "mavlink.tlog", tmp_path / "a.tlog")
    rc, err = _run(capsys, cmd, str(tmp_path))
    assert rc == 2 and "a folder without flight.jsonl" in err and "a.tlog" in err
    rc, err = _run(capsys, cmd, str(tmp_path / "sub_that_is_missing"))
    assert rc == 2


@pytest.mark.parametrize("cmd", ["replay", "plot"])
def test_not_a_log_is_exit_2(cmd, tmp_path, capsys):
    (tmp_path / "junk.tlog").write_bytes(b"hello world, not a log at all")
    rc, err = _run(capsys, cmd, str(tmp_path / "junk.tlog"))
    assert rc == 2 and "does not look like a .tlog" in err


def _cut(flight, tmp_path, corrupt: bool):
    d = tmp_path / "log"
    shutil.copytree(flight, d)
    f = d / "flight.jsonl"
    data = f.read_bytes()
    at = data.index(b"\n", len(data) // 2) + 1
    if corrupt:
        end = data.index(b"\n", at)
        f.write_bytes(data[:at] + b"x" * (end - at) + data[end:])
    else:
        f.write_bytes(data[: at + 20])  # a killed run: the last record is half written
    return d, at


@pytest.mark.parametrize("cmd", ["replay", "plot"])
def test_truncated_log_is_used_with_a_warning_exit_0(cmd, flight, tmp_path, capsys):
    d, at = _cut(flight, tmp_path, corrupt=False)
    extra = ["-o", str(tmp_path / "p.png")] if cmd == "plot" else []
    rc, err = _run(capsys, cmd, str(d), *extra)
    assert rc == 0 and f"truncated at byte {at}" in err and "warning" in err
    if cmd == "plot":
        assert (tmp_path / "p.png").stat().st_size > 10_000


@pytest.mark.parametrize("cmd", ["replay", "plot"])
def test_corrupt_log_is_exit_2_but_what_precedes_is_used(cmd, flight, tmp_path, capsys):
    d, at = _cut(flight, tmp_path, corrupt=True)
    extra = ["-o", str(tmp_path / "p.png")] if cmd == "plot" else []
    rc, err = _run(capsys, cmd, str(d), *extra)
    assert rc == 2 and f"corrupt record at byte {at}" in err
    if cmd == "plot":  # the picture still shows the flight up to the damage
        assert (tmp_path / "p.png").stat().st_size > 10_000
    else:
        assert "commands computed" in err


def test_replay_mismatch_is_the_negative_verdict_exit_1(flight, tmp_path, capsys):
    cfg = tmp_path / "other.toml"
    cfg.write_text("[gains]\nk1 = 1.5\n")
    rc, err = _run(capsys, "replay", str(flight), "--config", str(cfg), "--quiet")
    assert rc == 1


def test_bad_arguments_are_exit_2_not_systemexit(capsys):
    rc, err = _run(capsys, "replay")
    assert rc == 2 and "required" in err
    rc, err = _run(capsys, "no-such-command")
    assert rc == 2 and "invalid choice" in err
    assert _run(capsys, "--help")[0] == 0


def test_exit_status_of_each_error_kind():
    from offboard.cli import exit_status_of
    from offboard.errors import ConfigError, LinkError, LogError, ParamNotApplied

    assert exit_status_of(ConfigError("x")) == 2 and exit_status_of(LogError("x")) == 2
    assert exit_status_of(LinkError("x")) == 3 and exit_status_of(ParamNotApplied("x", "GUID_TIMEOUT")) == 3
    assert exit_status_of(KeyboardInterrupt()) == 130
    assert exit_status_of(FileNotFoundError(2, "No such file", "a.toml")) == 2


def test_flight_outcomes_map_to_the_table():
    from offboard.commands.common import flight_exit_status

    assert flight_exit_status("converged", 0) == 0
    assert flight_exit_status("timeout", 1) == 1
    assert flight_exit_status("aborted:target-not-found", 1) == 1
    for o in ("aborted:no-heartbeat", "aborted:no-telemetry", "aborted:link-lost", "aborted:offboard-not-ready"):
        assert flight_exit_status(o, 1) == 3
    assert flight_exit_status("aborted:interrupted", 1) == 130
    assert flight_exit_status("aborted:sigterm", 1) == 130


def test_replay_of_a_tlog_without_a_camera_says_why_it_only_holds(flight, capsys):
    rc, err = _run(capsys, "replay", str(flight / "mavlink.tlog"))
    assert "all" in err and "level holds" in err and "--camera virtual --target-ned" in err
    rc, err = _run(capsys, "replay", str(flight / "mavlink.tlog"), "--camera", "virtual", "--target-ned", "0,0,0")
    assert "level holds" not in err


def test_sigterm_outside_a_flight_is_noted_and_ends_in_130(monkeypatch, capsys):
    """A signal while no flight runner has its handlers (waiting for the vehicle, writing the
    results) does not kill the process mid-write: it is noted, and the command ends with 130."""
    import os
    import signal

    from offboard.commands import check_gains, common

    real = check_gains.run

    def run_and_get_signalled(args):
        os.kill(os.getpid(), signal.SIGTERM)  # arrives while the command works
        os.kill(os.getpid(), signal.SIGHUP)
        return real(args)
    monkeypatch.setattr(check_gains, "run", run_and_get_signalled)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["check-gains"]) == 130
    cap = capsys.readouterr()
    assert "all hold" in cap.out and "SIGTERM received" in cap.err  # the work was finished
    assert signal.getsignal(signal.SIGTERM) is before  # handlers restored
    with pytest.raises(KeyboardInterrupt):
        common.STOP.received[:] = ["SIGTERM"]
        common.check_not_stopped("while waiting")
    common.STOP.received.clear()
