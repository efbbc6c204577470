"""The baselines (kinematic IBVS, PBVS) flown through the product's runtime: the same Mission,
FlightRunner, failsafes and link as the backstepping law, only the law and the servo mode
(generic "guided": PX4 OFFBOARD, ArduPilot GUIDED) differ. Lockstep against the SITL, judged
by its truth; every SET_POSITION_TARGET_LOCAL_NED that reaches the vehicle is decoded and
checked (finite, inside the law's envelope)."""

from __future__ import annotations

import functools
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.baselines.factory import make_baseline
from offboard.baselines.setpoints import MASK_POSITION, MASK_VELOCITY_YAW_RATE, VelocitySetpoint
from offboard.config import load_config
from offboard.runtime.faults import parse_fault
from sitl.harness.lockstep import fly_lockstep
from offboard.runtime.machine import MissionParams
from offboard.vision.pnp import pad_pose
from sitl.camera import SimCamera
from sitl.server import SimVehicle

# one worker for the module: its flights are module fixtures / cached, shared by its tests
pytestmark = [pytest.mark.lockstep, pytest.mark.xdist_group("baseline-servo")]
CFGS = {ap: load_config(None, autopilot=ap) for ap in ("px4", "ardupilot")}
# the runtime's handling of a baseline is the subject, not its accuracy: the baselines trust the
# autopilot's estimate and wander with PX4's recorded errors
# (tests/closed_loop/test_laws_on_recorded_errors.py)
ESTIMATE = "position"
HOLD_MODE = {"px4": "AUTO.LOITER", "ardupilot": "GUIDED"}   # the dialect's "hold" without RC


class TargetCheck:
    """Wraps the vehicle: every position target we send is decoded and kept, with the time
    the vehicle received it; a non-finite field or a velocity beyond the envelope is `bad`."""

    EMITS_WHOLE_PACKETS = True   # its output is the SimVehicle's own, untouched

    def __init__(self, sim):
        self.sim = sim
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.targets: list = []      # (t_s, message)
        self.attitude_targets = 0
        self.bad: list = []

    def receive(self, data):
        for m in self.parser.parse_buffer(data) or []:
            t = m.get_type()
            if t == "SET_ATTITUDE_TARGET":
                self.attitude_targets += 1
            elif t == "SET_POSITION_TARGET_LOCAL_NED":
                self.targets.append((self.sim.t_s, m))
                vals = (m.x, m.y, m.z, m.vx, m.vy, m.vz, m.yaw, m.yaw_rate)
                if not all(math.isfinite(v) for v in vals) or math.hypot(m.vx, m.vy) > 2.0 + 1e-6 \
                        or abs(m.vz) > 1.0 + 1e-6 or abs(m.yaw_rate) > 1.0 + 1e-6 or m.coordinate_frame != 1:
                    self.bad.append(m)
        self.sim.receive(data)

    def __getattr__(self, name):
        return getattr(self.sim, name)


def law_for(kind, cfg):
    return make_baseline(kind, cfg.baseline_params(), solver=pad_pose)


def fly(autopilot, kind, faults=(), duration=25.0, law=None, **kw):
    cfg = CFGS[autopilot]
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg)
    v = TargetCheck(SimVehicle(autopilot, seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=0.0,
                               estimate_errors=ESTIMATE))
    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=duration), autopilot=autopilot,
                     bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), law=law or law_for(kind, cfg),
                     faults=[parse_fault(f) for f in faults], max_time_s=duration + 40.0, **kw)
    return v, r


@functools.cache
def clean_flight(autopilot, kind):
    return fly(autopilot, kind)


CASES = [(ap, k) for ap in ("px4", "ardupilot") for k in ("ibvs", "pbvs")]


@pytest.mark.parametrize("autopilot, kind", CASES)
def test_baseline_converges_through_the_mission_and_hands_back_holding(autopilot, kind):
    v, r = clean_flight(autopilot, kind)
    s = r.summary
    print(autopilot, kind, {k: s[k] for k in ("final_error_m", "settle_time_s", "peak_tilt_deg", "servo_time_s")})
    assert r.outcome == "converged", s["message"]
    assert s["controller"] == kind and r.mission.controller_name == kind
    assert s["position_source"] == "sim-truth" and s["final_error_m"] < 0.05
    assert math.dist(v.truth.pos_ned_m, CFGS[autopilot].desired.position_m) < 0.1   # still there after the hand-back
    # servo in generic "guided": targets only, no attitude target ever
    servo = [tr for tr in s["transitions"] if tr["to"] == "servo"][0]
    assert servo["reason"] == f"vehicle in {'OFFBOARD' if autopilot == 'px4' else 'GUIDED'}"
    assert v.attitude_targets == 0 and len(v.targets) == s["setpoints_sent"] and not v.bad
    masks = {m.type_mask for _, m in v.targets}
    assert masks <= {MASK_VELOCITY_YAW_RATE, MASK_POSITION}
    assert (MASK_VELOCITY_YAW_RATE in masks) == (kind == "ibvs")   # IBVS velocity, PBVS position (+ holds)
    # the hand-back leaves it holding position: the last target is a position hold, then the hold mode
    assert s["handback_mode"] == HOLD_MODE[autopilot] and s["vehicle_mode_at_end"] == HOLD_MODE[autopilot]
    assert v.targets[-1][1].type_mask == MASK_POSITION
    assert s["handback_hold_ok"] is True and s["handback_height_drift_m"] < 0.1
    assert s["setpoints_refused"] == 0 and r.exit_status == 0


def test_ardupilot_hand_back_ends_on_a_position_target_guided_holds():
    """GUIDED is the servo mode and the last hand-back mode: the hand-back must not end at once
    on the last velocity target (which GUIDED would fly for GUID_TIMEOUT): position holds first,
    and GUIDED holds the last one (a position target never times out) with nothing streamed."""
    v, r = clean_flight("ardupilot", "ibvs")
    tr = {t["to"]: t for t in r.summary["transitions"]}
    t_hb, t_done = tr["handback"]["t_host_s"], tr["done"]["t_host_s"]
    after = [m for t, m in v.targets if t >= t_hb - 1e-9]
    assert after and all(m.type_mask == MASK_POSITION for m in after)
    assert t_done - t_hb >= 0.25                                    # streamed, not one message
    assert not [m for t, m in v.targets if t > t_done + 1e-9]       # nothing after the end
    assert v.sim.ap.target is not None and not v.sim.ap.target.velocity_only
    assert not any("timeout" in e for _, e in v.sim.events)         # no velocity-target timeout


@pytest.mark.parametrize("autopilot, kind", [("ardupilot", "ibvs"), ("px4", "pbvs")])
def test_target_loss_holds_position(autopilot, kind):
    v, r = fly(autopilot, kind, faults=["target-loss@2"])
    s = r.summary
    assert r.outcome == "hold:target-lost" and r.safe, s["safe_state_message"]
    assert [f["kind"] for f in s["failsafes"]] == ["target-lost"]
    assert s["handback_mode"] == HOLD_MODE[autopilot] and s["handback_hold_ok"] is True
    assert v.targets[-1][1].type_mask == MASK_POSITION and not v.bad


def test_target_loss_with_reacquire_re_engages_the_law():
    cfg = CFGS["px4"]
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg)
    v = TargetCheck(SimVehicle("px4", seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), estimate_errors=ESTIMATE))
    params = MissionParams(takeoff_alt_m=3.0, servo_duration_s=25.0, reacquire_max=1, reacquire_window_s=3.0)
    r = fly_lockstep(v, cfg, params, autopilot="px4", bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz),
                     law=law_for("ibvs", cfg), faults=[parse_fault("target-loss@2:1")], max_time_s=60.0)
    assert r.outcome == "converged" and r.summary["reacquires"] == 1, r.summary["message"]
    assert not v.bad


@pytest.mark.parametrize("fault, outcome", [("telemetry-loss@2", "hold:telemetry-stale"),
                                            ("link-loss@2", "aborted:link-lost"),
                                            ("pilot-takeover@2", "aborted:pilot-takeover")])
def test_failsafes_with_a_baseline(fault, outcome):
    v, r = fly("ardupilot", "pbvs", faults=[fault])
    s = r.summary
    assert r.outcome == outcome and r.safe, (s["message"], s["safe_state_message"])
    assert not v.bad
    if fault.startswith("pilot"):
        assert s["setpoints_after_takeover"] == 0 and s["vehicle_mode_at_end"] == "ALT_HOLD"
    if fault.startswith("link"):
        # stopped sending: the last target is the hold of the telemetry-stale hand-back, long before the end
        assert v.targets[-1][0] < r.summary["sim_time_s"] - 5.0
    if fault.startswith("telemetry"):
        assert s["handback_mode"] == "GUIDED" and v.targets[-1][1].type_mask == MASK_POSITION


class NanEveryOther:
    """A real baseline whose every other step answers NaN and every fourth one ten times too
    fast (a law gone wrong)."""

    def __init__(self, law):
        self.law, self.kind, self.n = law, law.kind, 0

    envelope = property(lambda self: self.law.envelope)

    def reset(self, obs):
        self.law.reset(obs)

    def step(self, obs):
        self.n += 1
        sp = self.law.step(obs)
        if self.n % 2:
            return VelocitySetpoint(obs.t_s, (math.nan, 0.0, 0.0), 0.0)
        if sp is not None and self.n % 4 == 0:
            return VelocitySetpoint(sp.t_s, tuple(10.0 * c for c in sp.vel_ned_m_s), 10.0 * sp.yaw_rate_rad_s)
        return sp

    def hold(self, obs):
        return self.law.hold(obs)


def test_non_finite_or_too_fast_law_output_never_reaches_the_wire():
    law = NanEveryOther(law_for("ibvs", CFGS["px4"]))
    v, r = fly("px4", "ibvs", law=law)
    assert law.n > 100 and r.mission.targets_refused >= law.n // 2 - 1
    assert v.targets and not v.bad                       # every target on the wire is finite, inside the envelope
    assert r.mission.envelope_clamps > 0
    assert r.outcome == "converged", r.summary["message"]   # the hold went instead: still flies
