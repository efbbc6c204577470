"""Arguments as users type them: negative vectors, ports, URLs, --json -, --plot with
--no-log, plot file names, the top-level help, command discovery."""

import json
import sys
import types
from importlib import metadata

import pytest

from offboard import cli
from offboard.cli import build_parser, join_negative_values, main

pytestmark = pytest.mark.unit


# ---- negative vectors -------------------------------------------------------------------
def test_negative_vectors_reach_every_vector_option():
    p = build_parser()
    argv = ["fly", "--connect", "udpin:127.0.0.1:14540", "--camera", "virtual", "--target-ned", "-1,2,0",
            "--takeoff", "3"]
    assert join_negative_values(p, argv)[5] == "--target-ned=-1,2,0"
    args = p.parse_args(join_negative_values(p, argv))
    assert args.target_ned == (-1.0, 2.0, 0.0)
    # an unambiguous abbreviation, a plain negative number, and a flag left alone
    out = join_negative_values(p, ["plot", "x.tlog", "--target", "-0.8,1.7,-1.1"])
    assert out[-1] == "--target=-0.8,1.7,-1.1"
    assert join_negative_values(p, ["fly", "--duration", "-1"])[-1] == "--duration=-1"
    assert join_negative_values(p, ["fly", "--no-log", "--plot", "a.png"]) == ["fly", "--no-log", "--plot", "a.png"]


def test_negative_start_is_accepted_by_main(tmp_path, capsys):
    # plot's --target-ned parses before anything is read: the missing log is what fails
    assert main(["plot", str(tmp_path / "none"), "--target-ned", "-0.8,1.7,-1.1"]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "none"), "--target-ned", "-0.8,1.7"]) == 2
    assert "three finite numbers" in capsys.readouterr().err


# ---- ports and URLs ---------------------------------------------------------------------
@pytest.mark.parametrize("text,why", [("99999", "port 99999 is out of range"), ("0", "port 0 is out of range"),
                                      ("-5", "port -5 is out of range"), ("abc", "whole number")])
def test_port_numbers_are_checked_and_named(text, why):
    import argparse

    from offboard.commands.common import port_number

    with pytest.raises(argparse.ArgumentTypeError, match=why):
        port_number(text)
    p = argparse.ArgumentParser()
    from offboard.commands.common import add_port_argument

    add_port_argument(p)
    assert p.parse_args(["--port", "14541"]).port == 14541


@pytest.mark.parametrize("url", ["udpin:127.0.0.1:99999", "udpin:0.0.0.0:0", "tcp:127.0.0.1:70000"])
def test_fly_connect_with_a_bad_port_is_exit_2_naming_it(url, capsys):
    rc = main(["fly", "--connect", url, "--camera", "virtual", "--target-ned", "0,0,0", "--no-log"])
    err = capsys.readouterr().err
    port = url.rsplit(":", 1)[1]
    assert rc == 2 and f"port {port}" in err and "Traceback" not in err


def test_serial_url_without_pyserial_says_so(monkeypatch, capsys):
    from offboard.commands.common import check_connect_url
    from offboard.errors import ConfigError

    monkeypatch.setitem(sys.modules, "serial", None)  # import serial -> ImportError
    with pytest.raises(ConfigError, match="needs pyserial: pip install pyserial"):
        check_connect_url("/dev/ttyACM0,921600")
    rc = main(["fly", "--connect", "/dev/ttyACM0,921600", "--camera", "virtual", "--target-ned", "0,0,0"])
    assert rc == 2 and "pyserial" in capsys.readouterr().err


def test_unknown_url_is_a_clear_error():
    from offboard.commands.common import check_connect_url
    from offboard.errors import ConfigError

    with pytest.raises(ConfigError, match="use udpin:HOST:PORT"):
        check_connect_url("bogus-url")


# ---- output flags -----------------------------------------------------------------------
def test_plot_with_no_log_is_refused_before_anything_runs(capsys):
    rc = main(["fly", "--connect", "udpin:127.0.0.1:14540", "--no-log", "--plot", "p.png",
               "--camera", "virtual", "--target-ned", "0,0,0"])
    err = capsys.readouterr().err
    assert rc == 2 and "--plot draws the flight log, and --no-log records none" in err


def test_json_dash_is_stdout_in_replay(flight, capsys):
    assert main(["replay", str(flight), "--json", "-", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mismatches"] == 0 and out["samples"] > 900


def test_write_json_dash_and_a_bad_path(tmp_path, capsys):
    from offboard.commands.common import write_json
    from offboard.errors import ConfigError

    write_json("-", {"a": 1})
    assert json.loads(capsys.readouterr().out) == {"a": 1}
    write_json(str(tmp_path / "s.json"), {"b": 2})
    assert json.loads((tmp_path / "s.json").read_text()) == {"b": 2}
    with pytest.raises(ConfigError, match="cannot write"):
        write_json(str(tmp_path / "missing-dir" / "s.json"), {})


def test_plot_output_names(flight, tmp_path, capsys):
    from offboard.commands.plot import default_output

    assert main(["plot", str(flight), "-o", str(tmp_path / "noext")]) == 0
    err = capsys.readouterr().err
    assert (tmp_path / "noext.png").stat().st_size > 10_000 and not (tmp_path / "noext").exists()
    assert f"wrote {tmp_path / 'noext.png'}" in err
    assert main(["plot", str(flight), "-o", str(tmp_path / "p.gif")]) == 2
    assert "cannot write '.gif' images" in capsys.readouterr().err and not (tmp_path / "p.gif").exists()
    assert main(["plot", str(flight), "-o", str(tmp_path)]) == 2  # a folder
    # without -o: where --help says
    assert default_output(flight) == flight / "plot.png"
    assert default_output(tmp_path / "a.tlog") == tmp_path / "a.png"
    assert default_output(tmp_path / "a.ulg.xz") == tmp_path / "a.png"
    assert main(["plot", str(flight)]) == 0
    assert (flight / "plot.png").stat().st_size > 10_000
    assert "plot.png inside a log folder" in " ".join(build_parser()._subparsers._group_actions[0]
                                                      .choices["plot"].format_help().split())


# ---- help and discovery -----------------------------------------------------------------
def test_top_level_help_is_whole_sentences_and_the_exit_table(capsys):
    assert main(["--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "its gain checker and its flight-log tools." in out
    for row in ("0 success", "1 negative verdict", "2 bad arguments", "3 link or vehicle problem", "130 interrupted"):
        assert row in out


def _fake_entry_points(monkeypatch, tmp_path, body: str, name: str = "hello"):
    (tmp_path / "fake_offboard_cmd.py").write_text(body)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("fake_offboard_cmd", None)
    ep = metadata.EntryPoint(name, "fake_offboard_cmd:COMMAND", cli.ENTRY_POINT_GROUP)

    def eps(group=None, **kw):
        return [ep] if group == cli.ENTRY_POINT_GROUP else []
    monkeypatch.setattr(cli.metadata, "entry_points", eps)


def test_entry_point_commands_are_discovered_and_run(monkeypatch, tmp_path, capsys):
    _fake_entry_points(monkeypatch, tmp_path, (
        "import types\n"
        "def add_arguments(p):\n    p.add_argument('--start')\n"
        "def run(args):\n    print('start', args.start)\n    return 7\n"
        "COMMAND = types.SimpleNamespace(add_arguments=add_arguments, run=run, HELP='say hello')\n"))
    assert main(["hello", "--start", "-1,2,-3"]) == 7
    assert "start -1,2,-3" in capsys.readouterr().out
    assert main(["--help"]) == 0
    assert "say hello" in capsys.readouterr().out


def test_a_broken_entry_point_is_listed_as_not_available(monkeypatch, tmp_path, capsys):
    _fake_entry_points(monkeypatch, tmp_path, "import no_such_module_xyz\n")
    assert main(["hello"]) == 2
    assert "hello: not available" in capsys.readouterr().err


def test_vision_commands_are_listed_when_absent(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in ("calibrate", "detect", "teach"):
        assert name in out


def test_the_product_cli_module_never_names_the_simulator():
    import inspect

    src = inspect.getsource(cli)
    assert "sitl" not in src.replace("`sitl`", "")


def test_replay_plot_without_extension_writes_png(flight, tmp_path, capsys):
    assert main(["replay", str(flight), "--plot", str(tmp_path / "r"), "--quiet"]) == 0
    assert (tmp_path / "r.png").stat().st_size > 10_000 and not (tmp_path / "r").exists()
