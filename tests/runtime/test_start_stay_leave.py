"""Start, stay and leave like a careful pilot: wait until the vehicle is ready (saying what for),
hand back through the autopilot's dialect (ArduPilot BRAKE then GUIDED, LOITER only with RC;
PX4 AUTO.LOITER), then check it still holds its height."""

from __future__ import annotations

import pytest

from offboard.config import load_config
from offboard.runtime.clock import SimClock
from offboard.runtime.machine import Mission, MissionParams
from offboard.runtime.runner import FlightRunner
from tests.runtime.fake_link import FakeLink

# ArduPilot's SITL boots for 40 s of sim time (its EKF) like the real one: 2 s here where
# the boot is not what a test is about (test_realtime_udp waits for a real one)
BOOT_S = 2.0

BEARINGS = ((0.1, 0.0, 0.995), (-0.1, 0.0, 0.995), (0.0, 0.1, 0.995), (0.0, -0.1, 0.995))


def _fly(link, params=MissionParams(takeoff_alt_m=None, servo_duration_s=2.0), waits=None):
    cfg = load_config(None, autopilot=link.autopilot)
    mission = Mission(cfg, link, params)
    if waits is not None:
        mission.on_wait = waits.append
    clock = SimClock()
    runner = FlightRunner(mission, link, clock, bearings=lambda obs: BEARINGS[: len(cfg.target.points_m)],
                          goal_ned_m=(0.0, 0.0, -3.0), linger_s=0.0)
    return runner.run_lockstep(lambda dt: clock.advance(dt), cfg.control.rate_hz, 200.0), mission


@pytest.mark.unit
def test_ready_waits_for_the_position_estimate_and_says_so():
    """An ArduPilot booting: no position estimate for 40 s (a real EKF), 'PreArm:' texts every
    5 s until 30 s; fly right after boot waits instead of aborting, and the PreArm texts from
    before the position estimate came do not hold it back."""
    waits = []
    link = FakeLink(armed=False, estimate_after_s=40.0, prearm_ok_after_s=30.0, mode_name="STABILIZE")
    r, m = _fly(link, MissionParams(takeoff_alt_m=3.0, servo_duration_s=2.0), waits)
    # FakeLink has no `estimator`: the ready phase says once that it judges without it
    assert waits == ["waiting for telemetry",
                     "this link reports no estimator status: ready by the position estimate and pre-arm checks only",
                     "waiting for a position estimate (EKF origin / GPS)"]
    ready = next(t for t in m.transitions if t.src == "ready")
    assert ready.dst == "takeoff" and 40.0 <= ready.t_vehicle_s <= 40.1
    assert r.outcome != "aborted:not-ready" and link.armed


@pytest.mark.unit
def test_ready_waits_for_the_prearm_checks_before_a_takeoff():
    """Position there, pre-arm failing (SYS_STATUS's bit, as link.prearm_ok) until 48 s: the
    wait names the autopilot's own words."""
    waits = []
    link = FakeLink(armed=False, estimate_after_s=0.0, prearm_ok_after_s=48.0, mode_name="STABILIZE",
                    expose_prearm=True)
    r, m = _fly(link, MissionParams(takeoff_alt_m=3.0, servo_duration_s=2.0), waits)
    assert "waiting for pre-arm checks (PreArm: EKF attitude is bad)" in waits, waits
    ready = next(t for t in m.transitions if t.src == "ready")
    assert 48.0 <= ready.t_vehicle_s <= 48.1 and link.armed


@pytest.mark.unit
def test_ready_timeout_names_what_was_missing():
    link = FakeLink(estimate_after_s=1e9)
    r, m = _fly(link, MissionParams(takeoff_alt_m=None, ready_timeout_s=5.0))
    assert r.outcome == "aborted:not-ready" and "position estimate" in r.message
    assert link.stats.setpoints_sent == 0


@pytest.mark.unit
@pytest.mark.parametrize("autopilot, rc, refuse, modes, final", [
    ("ardupilot", False, frozenset(), ["brake", "hold"], "GUIDED"),
    ("ardupilot", True, frozenset(), ["brake", "loiter"], "LOITER"),
    ("ardupilot", False, frozenset({"brake"}), ["brake", "hold"], "GUIDED"),   # no BRAKE: straight to GUIDED
    ("px4", False, frozenset(), ["hold"], "AUTO.LOITER"),
])
def test_hand_back_follows_the_dialect(autopilot, rc, refuse, modes, final):
    link = FakeLink(autopilot=autopilot, rc_present=rc, refuse=refuse,
                    mode_name="GUIDED" if autopilot == "ardupilot" else "AUTO.LOITER")
    r, m = _fly(link)
    after_servo = link.requested_modes[link.requested_modes.index("offboard") + 1:]
    assert [x for i, x in enumerate(after_servo) if i == 0 or x != after_servo[i - 1]] == modes
    assert m.handed_back_mode == final and r.outcome == "converged", r.message
    assert r.summary["handback_hold_ok"] is True and r.summary["handback_height_drift_m"] < 0.05


@pytest.mark.unit
def test_hold_check_sees_a_vehicle_that_sinks_after_the_hand_back():
    """ArduPilot LOITER with its throttle low descends (its climb rate is the throttle stick):
    if the hand-back went there (a Mission told to, which the CLI refuses), the hold watch must
    see it, fall back to BRAKE, and the verdict must say so."""
    link = FakeLink(autopilot="ardupilot", rc_present=False, mode_name="GUIDED")
    cfg = load_config(None, autopilot="ardupilot")
    mission = Mission(cfg, link, MissionParams(takeoff_alt_m=None, servo_duration_s=2.0, handback="loiter"))
    clock = SimClock()
    runner = FlightRunner(mission, link, clock, bearings=lambda obs: BEARINGS[: len(cfg.target.points_m)],
                          goal_ned_m=(0.0, 0.0, -3.0), linger_s=0.0)
    r = runner.run_lockstep(lambda dt: clock.advance(dt), cfg.control.rate_hz, 200.0)
    assert mission.handed_back_mode == "LOITER"
    assert r.summary["handback_hold_ok"] is False and r.summary["handback_height_drift_m"] > 0.3
    assert r.outcome == "hold-failed:LOITER" and r.exit_status == 1
    assert "hold failed in LOITER: descended" in r.summary["hold_failed"][0] and link.mode_name == "BRAKE"


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_no_climb_past_the_takeoff_altitude_at_the_switch(autopilot):
    """From the end of the takeoff to the first servo setpoint (acquire, prestream, engage:
    our hover stream flies the vehicle, and ArduPilot GUIDED flies it too) the true height
    stays within 0.3 m of the takeoff altitude, though the flavour's hover parameter is a few
    percent off its true hover (measured before the height hold: +0.74 m on ArduPilot)."""
    from sitl.harness.lockstep import fly_lockstep
    from sitl.camera import SimCamera
    from sitl.server import SimVehicle

    cfg = load_config(None, autopilot=autopilot)
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg)
    v = SimVehicle(autopilot, seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=BOOT_S if autopilot == "ardupilot" else None)
    peak = {"h": 0.0, "states": set()}

    def progress(_t, m, _met):
        if m.state in ("acquire", "prestream", "engage"):
            peak["h"] = max(peak["h"], -v.truth.pos_ned_m[2])
            peak["states"].add(str(m.state))

    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=4.0), autopilot=autopilot,
                     bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), progress=progress)
    assert peak["states"] == {"acquire", "prestream", "engage"} and r.mission.engaged_s is not None
    assert peak["h"] <= 3.0 + 0.3, f"climbed to {peak['h']:.2f} m"


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot, final, via", [("px4", "AUTO.LOITER", ()), ("ardupilot", "GUIDED", ("BRAKE",))])
def test_hand_back_on_the_sitl_holds_its_height(autopilot, final, via):
    """The SITL's own flavours (ArduPilot LOITER without RC descends like the real one): the
    hand-back goes through the dialect and the vehicle is still at its height 10 s later."""
    from sitl.harness.lockstep import fly_lockstep
    from sitl.camera import SimCamera
    from sitl.server import SimVehicle

    cfg = load_config(None, autopilot=autopilot)
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg)
    v = SimVehicle(autopilot, seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=BOOT_S if autopilot == "ardupilot" else None)
    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=6.0), autopilot=autopilot,
                     bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), linger_s=10.0)
    s = r.summary
    modes = [e for _, e in v.events if e.startswith("mode ")]
    after = modes[next(i for i, e in enumerate(modes) if "-> OFFBOARD" in e or "-> GUIDED_NOGPS" in e) + 1:]
    assert [e.split("-> ")[1].split(" ")[0] for e in after] == [*via, final], modes
    assert s["handback_mode"] == final and s["handback_watch_s"] >= 10.0
    assert s["handback_hold_ok"] is True and s["handback_height_drift_m"] < 0.3, s
    assert -v.truth.pos_ned_m[2] > 1.5
