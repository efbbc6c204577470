"""Real time over loopback against the SITL's socket servers (a few short runs: slow tier)."""

from __future__ import annotations

import json

import pytest

from offboard.cli import main
from sitl.harness.loopback import free_port
from tests.setpoint_stream import assert_paced

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


@pytest.mark.parametrize("autopilot", ["px4"])
def test_sim_over_udp_or_tcp_converges(autopilot, tmp_path):
    """pymavlink over loopback (PX4 UDP), the flavour's preset (sim loads it). ArduPilot over
    TCP: test_fly_ardupilot_started_at_boot_waits_then_converges (its SITL boots for 40 s)."""
    from offboard.config import load_config

    port = free_port("udp" if autopilot == "px4" else "tcp")
    out = tmp_path / "rt.json"
    # --duration caps the servo (on the host clock, which a loaded machine runs ahead of the
    # vehicle's): it settles well within it, then 3 s under 5 cm end it
    rc = main(["sim", "--log", str(tmp_path / "log"), "--link", "udp", "--autopilot", autopilot,
               "--port", str(port), "--duration", "40", "--json", str(out)])
    s = json.loads(out.read_text())
    print(autopilot, {k: s[k] for k in ("outcome", "final_error_m", "settle_time_s", "peak_tilt_deg", "setpoint_rate_hz", "wall_time_s")})
    assert rc == 0 and s["outcome"] == "converged", s["message"]
    assert s["final_error_m"] < 0.05 and s["peak_tilt_deg"] < 35.0
    assert_paced(tmp_path / "log", load_config(autopilot=autopilot).control.rate_hz)
    assert s["hover_source"] == "autopilot"


def test_fly_virtual_camera_against_external_sitl(tmp_path):
    """`offboard fly --autopilot px4` against the SITL server as an external autopilot (UDP).

    The virtual camera's position follows the velocity, anchored to the wandering estimate
    (offboard/runtime/anchored.py); the SITL's truth must then be near the goal too, not off by
    the estimate's +-0.6 m wander (measured before the fix: 0.47 m mean, never converged)."""
    import math

    from offboard.config import load_config
    from sitl.server import serve

    port = free_port()
    server = serve("px4", port=port, start_pos_ned_m=(1.5, -1.0, 0.0))
    try:
        out = tmp_path / "fly.json"
        rc = main(["fly", "--connect", f"udpin:127.0.0.1:{port}", "--autopilot", "px4", "--no-log", "--takeoff", "3",
                   "--camera", "virtual", "--target-ned", "0,0,0", "--duration", "40", "--json", str(out)])
        with server.lock:
            true_pos = server.sim.truth.pos_ned_m
    finally:
        server.stop()
    s = json.loads(out.read_text())
    goal = load_config(None, autopilot="px4").desired.position_m
    true_err = math.dist(true_pos, goal)
    print({k: s[k] for k in ("outcome", "final_error_m", "settle_time_s", "peak_tilt_deg", "wall_time_s")}, "truth", true_err)
    assert rc == 0 and s["outcome"] == "converged", s["message"]
    assert s["final_error_m"] < 0.05 and s["peak_tilt_deg"] < 35.0
    # the camera is posed by the SITL's truth where fly uses runtime.camera_pose (CLI), else anchored
    assert s["autopilot"] == "px4" and (s["position_source"] == "sim-truth"
                                        or s["position_source"].startswith("autopilot velocity anchored"))
    assert true_err < 0.3, f"true position {true_err:.2f} m from the goal"


def test_fly_refuses_without_heartbeat(tmp_path):
    """--connect-timeout bounds the wait for a heartbeat: it waits that long, then gives up long
    before the default timeout would (the gap between the two is the room for a busy machine)."""
    from offboard.cli import build_parser

    default_s = build_parser().parse_args(["fly", "--connect", "udpin:127.0.0.1:1"]).connect_timeout
    out = tmp_path / "none.json"
    rc = main(["fly", "--connect", f"udpin:127.0.0.1:{free_port()}", "--no-log", "--camera", "virtual",
               "--target-ned", "0,0,0", "--connect-timeout", "0.5", "--json", str(out)])
    s = json.loads(out.read_text())
    assert rc == 3 and s["outcome"] == "aborted:no-heartbeat" and s["setpoints_sent"] == 0  # link problem
    assert "within 0.5 s" in s["message"] and 0.5 <= s["wall_time_s"] < default_s, s


def test_fly_ardupilot_started_at_boot_waits_then_converges(tmp_path):
    """`offboard fly` against an ArduPilot SITL (TCP) the moment it boots: no position
    estimate for the first seconds (boot shortened to 6 s here; 40 s by default, like the
    real EKF), pre-arm failing meanwhile; the ready phase waits, then it takes off and servos."""
    from sitl.server import serve

    port = free_port("tcp")
    server = serve("ardupilot", port=port, start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=6.0)
    try:
        out = tmp_path / "fly.json"
        rc = main(["fly", "--connect", f"tcp:127.0.0.1:{port}", "--autopilot", "ardupilot", "--no-log", "--takeoff", "3",
                   "--camera", "virtual", "--target-ned", "0,0,0", "--duration", "40", "--json", str(out)])
    finally:
        server.stop()
    s = json.loads(out.read_text())
    ready = next(t for t in s["transitions"] if t["from"] == "ready")
    print({k: s[k] for k in ("outcome", "final_error_m", "wall_time_s")}, ready)
    assert ready["to"] == "takeoff" and ready["t_s"] >= 6.0   # on the vehicle's boot clock
    assert rc == 0 and s["outcome"] == "converged", s["message"]
    assert s["handback_mode"] == "GUIDED" and s["handback_hold_ok"] is True, s   # BRAKE, then GUIDED holds
