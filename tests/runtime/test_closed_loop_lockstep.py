"""Closed loop through the real link bytes against sitl.server.SimVehicle, lockstep, both
flavours, and every fault injected mid-servo."""

from __future__ import annotations

import functools
import json
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.cli import main
from offboard.config import load_config
from offboard.runtime.faults import FAULT_OUTCOMES, parse_fault
from sitl.harness.lockstep import fly_lockstep
from offboard.runtime.machine import MissionParams
from offboard.safety.envelope import command_in_envelope
from offboard.types import Command
from sitl.camera import SimCamera
from sitl.server import SimVehicle

# ArduPilot's SITL boots for 40 s of sim time (its EKF) like the real one: 2 s here where
# the boot is not what a test is about (test_realtime_udp waits for a real one)
BOOT_S = 2.0

pytestmark = pytest.mark.lockstep

# each flavour flies its preset, as `offboard sim --autopilot X` does
CFGS = {ap: load_config(None, autopilot=ap) for ap in ("px4", "ardupilot")}


class WireCheck:
    """Wraps the vehicle: every SET_ATTITUDE_TARGET we send is decoded and checked."""

    EMITS_WHOLE_PACKETS = True  # its output is the SimVehicle's own, untouched

    def __init__(self, sim, cfg):
        self.sim = sim
        self.cfg = cfg
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.setpoints = 0
        self.bad = []

    def receive(self, data):
        for m in self.parser.parse_buffer(data) or []:
            if m.get_type() == "SET_ATTITUDE_TARGET":
                self.setpoints += 1
                cmd = Command(0.0, (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate), m.thrust)
                if m.type_mask != 128 or not command_in_envelope(cmd, self.cfg.limits):
                    self.bad.append(m)
        self.sim.receive(data)

    def __getattr__(self, name):
        return getattr(self.sim, name)


def fly(autopilot, faults=(), duration=40.0, cfg=None, **kw):
    cfg = cfg or CFGS[autopilot]
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg)
    v = WireCheck(SimVehicle(autopilot, seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=BOOT_S if autopilot == "ardupilot" else None), cfg)
    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=duration), autopilot=autopilot,
                     bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz),
                     faults=[parse_fault(f) for f in faults], **kw)
    return v, r


@functools.cache
def fault_free_flight(autopilot):
    """The fault-free flight of each flavour, flown once for the tests that assert on it."""
    return fly(autopilot)


@pytest.mark.xdist_group("fault-free-flights")  # one worker: the flights are shared (cache above)
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_converges_inprocess(autopilot):
    v, r = fault_free_flight(autopilot)
    s = r.summary
    print(autopilot, {k: s[k] for k in ("final_error_m", "settle_time_s", "peak_tilt_deg", "wall_time_s")})
    assert r.outcome == "converged", s["message"]
    assert s["final_error_m"] < 0.05
    assert s["peak_tilt_deg"] < 35.0
    assert s["setpoint_rate_hz"] == pytest.approx(100.0, rel=0.02)
    assert v.setpoints > 1000 and not v.bad
    assert s["hover_source"] == "autopilot"
    assert not v.crashed and v.mode_name in ("AUTO.LOITER", "GUIDED", "LOITER")  # handed back to hold
    assert r.exit_status == 0


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("fault", sorted(FAULT_OUTCOMES))
def test_fault_ends_in_designed_safe_state(autopilot, fault):
    spec = f"{fault}@4:1" if fault == "nan-telemetry" else f"{fault}@4"
    v, r = fly(autopilot, [spec])
    s = r.summary
    assert r.outcome == FAULT_OUTCOMES[fault], s["message"]
    assert r.safe and r.exit_status == 0, s["safe_state_message"]
    assert not v.crashed
    assert not v.bad  # never a NaN or out-of-envelope setpoint on the wire
    kinds = [f["kind"] for f in s["failsafes"]]
    first = {"target-loss": "target-lost", "telemetry-loss": "telemetry-stale", "nan-telemetry": "telemetry-stale",
             "link-loss": "telemetry-stale", "pilot-takeover": "pilot-takeover"}[fault]
    assert kinds and kinds[0] == first
    assert s["failsafes"][0]["time_s"] == pytest.approx(4.0, abs=0.7)
    assert s["failsafes"][0]["message"]
    if fault == "link-loss":
        assert "link-lost" in kinds
        # the autopilot's own failsafe flies it now: PX4 RTL (lands), ArduPilot guided timeout
        assert any("offboard signal" in e or "guided timeout" in e for _, e in v.events)
    else:
        assert -v.truth.pos_ned_m[2] > 1.0  # airborne
    if fault == "pilot-takeover":
        assert s["setpoints_after_takeover"] == 0
        assert s["takeover_detect_s"] <= 0.15
        assert v.mode_name in ("POSCTL", "ALT_HOLD")
    elif fault != "link-loss":
        assert v.mode_name in ("AUTO.LOITER", "GUIDED", "LOITER")
    if fault == "nan-telemetry":
        assert s["samples_dropped"] > 10


@pytest.mark.parametrize("link_timeout_s", [0.6, 2.5])
def test_link_timeout_comes_from_the_config(link_timeout_s):
    """safety.link_timeout_s decides when a silent link counts as lost (was a fixed 1.5 s)."""
    import dataclasses

    base = CFGS["px4"]
    cfg = dataclasses.replace(base, safety=dataclasses.replace(base.safety, link_timeout_s=link_timeout_s))
    v, r = fly("px4", ["link-loss@4"], cfg=cfg)
    lost = [f for f in r.summary["failsafes"] if f["kind"] == "link-lost"]
    assert r.outcome == "aborted:link-lost" and lost, r.summary["failsafes"]
    assert lost[0]["time_s"] == pytest.approx(4.0 + link_timeout_s, abs=0.15)


def test_ctrl_c_hands_back_to_hold():
    state = {"n": 0}

    def progress(t, mission, metrics):
        if mission.state == "servo":
            state["n"] += 1
            if state["n"] == 300:
                raise KeyboardInterrupt

    v, r = fly("px4", progress=progress)
    assert r.outcome == "aborted:interrupted"
    assert v.mode_name == "AUTO.LOITER" and not v.crashed
    assert any(f["kind"] == "stop" for f in r.summary["failsafes"])


@pytest.mark.xdist_group("default-sim-flight")  # one worker flies the session's flight (tests/conftest.py)
def test_default_sim_command(default_sim_flight):
    rc, s, sleeps = default_sim_flight  # `offboard sim --no-log --json F`, flown once (tests/conftest.py)
    for key in ("outcome", "final_error_m", "settle_time_s", "peak_tilt_deg", "min_altitude_m", "setpoints_sent",
                "setpoint_rate_hz", "sim_time_s", "wall_time_s", "failsafes"):
        assert key in s
    assert rc == 0 and s["outcome"] == "converged"
    assert s["settle_time_s"] is not None and s["settle_time_s"] <= 25.0
    # lockstep never waits for the wall clock (its speed is the machine's: a loaded one runs it
    # slower than real time, so the wall time is no evidence either way)
    assert sleeps == 0


@pytest.mark.parametrize("argv", [["sim", "--fault", "bogus@1"], ["sim", "--start", "1,2"],
                                  ["sim", "--start", "1,2,0"], ["sim", "--fault", "link-loss@-1"],
                                  ["sim", "--config", "/nonexistent.toml"]])
def test_bad_arguments_exit_2(argv, capsys):
    assert main(argv + ["--no-log"]) == 2
    assert capsys.readouterr().err.strip()


def test_fault_run_exit_status_reflects_safe_state(tmp_path):
    out = tmp_path / "f.json"
    assert main(["sim", "--no-log", "--fault", "target-loss@3", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert s["outcome"] == "hold:target-lost" and s["failsafes"][0]["kind"] == "target-lost"
    assert math.isfinite(s["min_altitude_m"]) and s["min_altitude_m"] > 1.0


@pytest.mark.xdist_group("fault-free-flights")
@pytest.mark.parametrize("autopilot, changed", [("px4", {"COM_OF_LOSS_T": 1.0}),
                                                ("ardupilot", {"GUID_TIMEOUT": 3.0, "GUID_OPTIONS": 0.0})])
def test_parameters_changed_for_offboard_are_restored_at_hand_back(autopilot, changed):
    v, r = fault_free_flight(autopilot)
    assert r.outcome == "converged", r.summary["message"]
    assert sorted(r.summary["params_restored"]) == sorted(changed)
    for name, default in changed.items():
        assert v.params[name] == pytest.approx(default), name
