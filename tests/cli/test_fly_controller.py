"""--controller on `offboard fly` and `offboard sim`: a baseline flown by the product's runtime
(the same mission, failsafes, link and log), named in the summary and the log; `replay` of its
log refuses clearly; what a baseline cannot fly is refused before anything connects (exit 2)."""

from __future__ import annotations

import json

import pytest

from offboard.cli import main
from sitl.harness.loopback import free_port


def _header_meta(log_dir) -> dict:
    with open(log_dir / "flight.jsonl") as f:
        kind, hdr = json.loads(f.readline())
    assert kind == "hdr"
    return hdr["meta"]


@pytest.mark.realtime
def test_fly_ibvs_against_the_loopback_sitl_converges_and_its_log_says_so(tmp_path, capsys):
    """`offboard fly --controller ibvs` over UDP on 127.0.0.1 to the SITL server (PX4), wall clock."""
    from sitl.server import serve

    port = free_port("udp")
    # the position-only estimate error: on PX4's recorded velocity error IBVS, which flies on
    # it, ends off the goal by design (tests/closed_loop/test_laws_on_recorded_errors.py)
    server = serve("px4", port=port, start_pos_ned_m=(0.8, -0.5, 0.0), estimate_errors="position")
    out, log = tmp_path / "fly.json", tmp_path / "log"
    try:
        rc = main(["fly", "--connect", f"udpin:127.0.0.1:{port}", "--camera", "virtual", "--target-ned", "0,0,0",
                   "--takeoff", "2.5", "--controller", "ibvs", "--duration", "40", "--connect-timeout", "5",
                   "--json", str(out), "--log", str(log)])
    finally:
        server.stop()
    s = json.loads(out.read_text())
    print({k: s[k] for k in ("outcome", "final_error_m", "settle_time_s", "wall_time_s", "handback_mode")})
    assert rc == 0 and s["outcome"] == "converged", s["message"]
    assert s["controller"] == "ibvs" and s["position_source"] == "sim-truth" and s["final_error_m"] < 0.05
    assert s["handback_mode"] == "AUTO.LOITER" and s["handback_hold_ok"] is True
    assert s["setpoints_refused"] == 0 and not s["failsafes"]
    assert _header_meta(log)["controller"] == "ibvs"
    assert "[controller ibvs]" in capsys.readouterr().out


@pytest.mark.lockstep
def test_sim_pbvs_log_names_it_and_replay_refuses_it(tmp_path, capsys):
    out, log = tmp_path / "sim.json", tmp_path / "log"
    rc = main(["sim", "--controller", "pbvs", "--autopilot", "ardupilot", "--ekf-boot", "0", "--json", str(out),
               "--log", str(log)])
    s = json.loads(out.read_text())
    assert rc == 0 and s["outcome"] == "converged" and s["controller"] == "pbvs", s["message"]
    assert s["handback_mode"] == "GUIDED" and s["handback_hold_ok"] is True
    assert _header_meta(log)["controller"] == "pbvs"
    capsys.readouterr()
    assert main(["replay", str(log), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "flown by the pbvs baseline" in err and "mismatch" not in err
    # the plot says which law flew, and why it has no backstepping errors to draw
    from offboard.logs.plot import series_from_own_log
    from offboard.logs.sources import open_log

    assert series_from_own_log(open_log(log)).controller == "pbvs"
    png = tmp_path / "p.png"
    assert main(["plot", str(log), "-o", str(png)]) == 0 and png.stat().st_size > 10_000


@pytest.mark.lockstep
def test_sim_json_names_the_default_controller(tmp_path):
    out = tmp_path / "sim.json"
    assert main(["sim", "--no-log", "--json", str(out), "--duration", "3"]) in (0, 1)
    assert json.loads(out.read_text())["controller"] == "backstepping"


@pytest.mark.lockstep
def test_sim_ibvs_on_rendered_images_converges_by_truth(tmp_path):
    """The camera source is whatever the command has: a baseline on the image pipeline too."""
    out = tmp_path / "sim.json"
    # the wiring is the subject: IBVS trusts the autopilot's velocity, which the recorded errors move
    assert main(["sim", "--controller", "ibvs", "--camera", "images", "--estimate-errors", "position", "--no-log",
                 "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["controller"] == "ibvs" and s["outcome"] == "converged" and s["position_source"] == "sim-truth"
    assert s["final_error_m"] < 0.05 and s["handback_hold_ok"] is True


@pytest.mark.unit
@pytest.mark.parametrize("argv, why", [
    (["sim", "--controller", "ibvs", "--teach", "x.toml", "--no-log"], "--teach records the goal"),
    (["fly", "--connect", "udpin:127.0.0.1:9", "--camera", "virtual", "--target-ned", "0,0,0", "--controller",
      "pbvs", "--teach", "x.toml", "--no-log"], "--teach records the goal"),
    (["sim", "--controller", "lqr", "--no-log"], "invalid choice"),
])
def test_what_a_baseline_cannot_fly_is_refused_with_the_reason(argv, why, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert why in capsys.readouterr().err
    assert not (tmp_path / "x.toml").exists()
