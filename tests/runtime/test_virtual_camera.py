"""The virtual camera of `offboard fly`, in lockstep against the PX4 flavour with its position
estimate wandering +-0.6 m like PX4 SIH's while its velocity does not (estimate_errors
"position"): the anchoring integrates the autopilot's velocity, so it is the answer to a
position wander only; on the recorded errors, whose velocity errs too, it is not."""

from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.lockstep

from offboard.config import load_config
from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from offboard.runtime.anchored import AnchoredPosition
from offboard.runtime.clock import SimClock
from offboard.runtime.runner import FlightRunner
from offboard.runtime.machine import Mission, MissionParams
from offboard.types import Observation
from offboard.vision.virtual import virtual_bearings
from sitl.server import SimVehicle


def _obs(t, pos, vel):
    return Observation(t, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), vel, pos_ned_m=pos)


def test_anchored_position_follows_velocity_and_is_pulled_to_the_estimate():
    a = AnchoredPosition(tau_s=10.0)
    assert a.update(_obs(0.0, (1.0, 2.0, -3.0), (0.0, 0.0, 0.0))) == (1.0, 2.0, -3.0)
    # the estimate jumps by 0.5 m while the vehicle does not move: barely followed
    p = a.update(_obs(0.01, (1.5, 2.0, -3.0), (0.0, 0.0, 0.0)))
    assert p[0] == pytest.approx(1.0 + 0.5 * 0.01 / 10.0)
    # velocity is integrated: 1 m/s for 1 s moves it 1 m whatever the (still) estimate says
    for i in range(2, 102):
        p = a.update(_obs(i * 0.01, (1.5, 2.0, -3.0), (1.0, 0.0, 0.0)))
    assert 1.95 < p[0] < 2.01 and p[1] == pytest.approx(2.0) and p[2] == pytest.approx(-3.0)
    # held still, it converges on the estimate with tau
    for i in range(102, 102 + 3000):
        p = a.update(_obs(i * 0.01, (1.5, 2.0, -3.0), (0.0, 0.0, 0.0)))
    assert p[0] == pytest.approx(1.5, abs=0.03)
    # a clock jump (reboot) re-anchors to the estimate
    assert a.update(_obs(50.0, (7.0, 8.0, -9.0), (0.0, 0.0, 0.0))) == (7.0, 8.0, -9.0)
    with pytest.raises(ValueError):
        AnchoredPosition(0.0)


def _fly_virtual(anchor_tau_s):
    cfg = load_config(None, autopilot="px4")
    sim = SimVehicle("px4", seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), estimate_errors="position")
    tr = MemoryTransport(sim.receive)
    link = PymavlinkLink(tr, vel_max_age_s=cfg.safety.telemetry_timeout_s)
    mission = Mission(cfg, link, MissionParams(takeoff_alt_m=3.0, servo_duration_s=25.0))
    goal = tuple(cfg.desired.position_m)
    anchor = AnchoredPosition(anchor_tau_s) if anchor_tau_s else None
    cam = {"pos": None}

    def bearings(o):
        cam["pos"] = anchor.update(o) if anchor else o.pos_ned_m
        return virtual_bearings(cfg.target.points_m, cam["pos"], o.q_wxyz, cfg.camera.fov_deg, cfg.camera.mount_rpy_deg)

    late = []

    def after(_t, m, _metrics):
        if m.state == "servo" and m.engaged_s is not None and runner.clock.now() - m.engaged_s > 15.0:
            late.append((math.dist(cam["pos"], goal), math.dist(sim.truth.pos_ned_m, goal)))

    def step(dt):
        tr.feed(sim.advance(dt))
        return sim.t_s

    runner = FlightRunner(mission, link, SimClock(), bearings=bearings, truth=lambda: sim.truth,
                          progress=after, crashed=lambda: sim.crashed, linger_s=0.0, confirm_s=1e9)  # servo 25 s
    runner.run_lockstep(step, cfg.control.rate_hz, 120.0)
    assert mission.outcome == "done" and not sim.crashed, mission.message
    return max(c for c, _ in late), max(t for _, t in late)


def test_virtual_camera_on_the_raw_estimate_chases_its_wander():
    """The cause of the old `fly --camera virtual` failure, kept measurable."""
    cam_err, true_err = _fly_virtual(None)
    print("raw estimate: camera-frame error", cam_err, "true error", true_err)
    assert cam_err > 0.1 and true_err > 0.3


def test_virtual_camera_anchored_converges_in_its_frame_and_in_truth():
    cam_err, true_err = _fly_virtual(30.0)
    print("anchored: camera-frame error", cam_err, "true error", true_err)
    assert cam_err < 0.05
    assert true_err < 0.2
