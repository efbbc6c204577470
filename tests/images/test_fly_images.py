"""`offboard fly --camera images` against the SITL's socket server (what `offboard sitl` runs)
on loopback, as an external autopilot: frames rendered from the ground truth the autopilot
sends (HIL_STATE_QUATERNION) -> detect -> bearings -> law, in real time. Refused (exit 2)
when the autopilot sends no truth."""

from __future__ import annotations

import json

import pytest

from offboard.cli import main
from sitl.harness.loopback import free_port

pytestmark = [pytest.mark.realtime]


def test_fly_on_rendered_images_from_the_sitls_truth_converges(tmp_path):
    from sitl.server import serve

    port = free_port()
    server = serve("px4", port=port, start_pos_ned_m=(1.5, -1.0, 0.0))
    try:
        out = tmp_path / "fly.json"
        rc = main(["fly", "--connect", f"udpin:127.0.0.1:{port}", "--no-log", "--takeoff", "3", "--camera", "images",
                   "--target-ned", "0,0,0", "--pixel-noise", "1", "--duration", "40", "--json", str(out)])
    finally:
        server.stop()
    s = json.loads(out.read_text())
    print({k: s.get(k) for k in ("outcome", "final_error_m", "settle_time_s", "wall_time_s", "images")})
    assert rc == 0 and s["outcome"] == "converged", s["message"]
    assert s["position_source"] == "sim-truth" and s["final_error_m"] < 0.05
    assert s["camera"] == "images" and s["images"]["frames_used"] > 100 and s["images"]["errors"] == 0


def test_fly_images_refuses_an_autopilot_without_ground_truth(tmp_path, capsys):
    from sitl.server import serve

    port = free_port()
    server = serve("px4", port=port)
    with server.lock:  # a real PX4: HIL_STATE_QUATERNION is not a stream it serves
        server.sim.ap.STREAMS = frozenset(server.sim.ap.STREAMS) - {"HIL_STATE_QUATERNION"}
    try:
        rc = main(["fly", "--connect", f"udpin:127.0.0.1:{port}", "--no-log", "--takeoff", "3", "--camera", "images",
                   "--target-ned", "0,0,0", "--json", str(tmp_path / "s.json")])
        sent = server.sim.ap.armed
    finally:
        server.stop()
    assert rc == 2
    assert "sends none" in capsys.readouterr().err
    assert not sent   # refused before anything flew


def test_fly_teach_records_the_hover_and_sends_no_setpoint(tmp_path):
    """`fly --teach`: after the ready phase and the takeoff, the bearings of the rendered
    frames with the attitude of that moment become the [desired] fragment; no servo."""
    import math
    import tomllib

    from sitl.server import serve

    port = free_port()
    server = serve("px4", port=port, start_pos_ned_m=(1.2, 0.6, 0.0))
    try:
        out, frag = tmp_path / "fly.json", tmp_path / "taught.toml"
        rc = main(["fly", "--connect", f"udpin:127.0.0.1:{port}", "--no-log", "--takeoff", "3", "--camera", "images",
                   "--target-ned", "0,0,0", "--teach", str(frag), "--json", str(out)])
        with server.lock:
            true_pos = server.sim.truth.pos_ned_m
    finally:
        server.stop()
    s = json.loads(out.read_text())
    assert rc == 0 and s["outcome"] == "done:taught", s["message"]
    assert s["setpoints_sent"] == 0
    # the default window (1 s on the vehicle clock) of rendered frames, averaged: how many frames
    # fit in it is the renderer's share of the CPU, not the subject
    t_first, t_last = s["taught_t_s"]
    assert s["taught_samples"] > 1 and t_last - t_first >= 1.0, s
    d = tomllib.loads(frag.read_text())["desired"]
    assert math.dist(d["position_m"], true_pos) < 0.1   # where it hovers (the SITL's hold wanders a little)
