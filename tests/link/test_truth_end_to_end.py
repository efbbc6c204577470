"""The SITL's own ground truth and IMU streams through the product's link, end to end (nothing
hand-built): HIL_STATE_QUATERNION (PX4) / SIM_STATE (ArduPilot) about the SITL's
GPS_GLOBAL_ORIGIN equal the simulated vehicle's true pose; ArduPilot's RAW_IMU reaches
Observation.accel_frd_m_s2 and the thrust estimator; and `offboard fly` against `offboard sitl`
is judged by sim-truth. Decoding of hand-built messages: test_truth_imu.py."""

from __future__ import annotations

import math
import signal
import subprocess
import sys

import pytest

from sitl.harness.loopback import free_port
from tests.link.helpers import drop_messages, make, run, until

# 1e-7 deg of latitude is 1.11 cm (of longitude at 47 deg: 0.75 cm), alt 1 mm: the integer
# fields' quantisation, plus the geodesy's < 0.12 % mismatch over these few metres (< 0.5 cm)
POS_TOL_M = 0.02
VEL_TOL_M_S = 0.011    # HIL_STATE_QUATERNION's cm/s rounding (SIM_STATE: float m/s)
Q_TOL = 1e-4           # float32 quaternion components
BOOT_S = {"px4": None, "ardupilot": 0.0}   # the ArduPilot EKF's 40 s boot is not the subject here


class History:
    """Tap.advance in 1 ms steps, keeping the SITL's true state at each (the instant a truth
    message was built is one of them)."""

    def __init__(self, tap):
        self.tap = tap
        self.states: dict[int, object] = {}   # sim time (ms) -> sitl Truth
        advance = tap.advance

        def fine(dt_s: float) -> bytes:
            out = b""
            for _ in range(int(round(dt_s * 1000))):
                out += advance(0.001)
                self.states[int(round(tap.t_s * 1000))] = tap.sim.truth
            return out
        tap.advance = fine

    def at(self, t_ms: int):
        return self.states[t_ms]

    def matching(self, sample, since_ms: int) -> list[int]:
        """The instants (ms) since since_ms whose true position, velocity and attitude all
        equal the sample's within the tolerances."""
        return [k for k, v in self.states.items() if k >= since_ms and _equal(sample, v)]


def _equal(sample, tru) -> bool:
    return (all(abs(a - b) <= POS_TOL_M for a, b in zip(sample.pos_ned_m, tru.pos_ned_m))
            and all(abs(a - b) <= VEL_TOL_M_S for a, b in zip(sample.vel_ned_m_s, tru.vel_ned_m_s))
            and all(abs(a - b) <= Q_TOL for a, b in zip(sample.q_wxyz, tru.q_wxyz)))


def _take_off(tap, tr, link, alt_m: float = 3.0) -> None:
    """The autopilot's own takeoff, through the link (so the vehicle moves while we compare)."""
    p = link.set_mode("takeoff", tap.t_s)
    assert until(tap, tr, link, lambda: link.mode_is("takeoff"), 3.0), (link.mode_name, p.describe())
    p = link.arm(True, tap.t_s)
    assert until(tap, tr, link, lambda: link.armed, 3.0), p.describe()
    p = link.takeoff(alt_m, tap.t_s)
    assert until(tap, tr, link, lambda: p.done, 3.0) and p.ok, p.describe()


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_link_truth_equals_the_sitl_vehicles_true_pose_in_flight(autopilot):
    tap, tr, link = make(autopilot, start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=BOOT_S[autopilot])
    hist = History(tap)
    run(tap, tr, link, 1.2)
    link.request_telemetry(50.0, tap.t_s)
    _take_off(tap, tr, link)
    checked, speed_max = 0, 0.0
    for _ in range(300):                                   # 3 s of the climb, every 10 ms
        run(tap, tr, link, 0.01)
        s = link.truth
        assert s is not None and link.truth_origin == "gps-global-origin"
        if autopilot == "px4":                             # time_usec: the instant it was built
            tru = hist.at(int(round(s.t_s * 1000)))
            assert s.pos_ned_m == pytest.approx(tru.pos_ned_m, abs=POS_TOL_M)
            assert s.vel_ned_m_s == pytest.approx(tru.vel_ned_m_s, abs=VEL_TOL_M_S)
            assert s.q_wxyz == pytest.approx(tru.q_wxyz, abs=Q_TOL)
        else:                                              # no time stamp: built within 30 ms
            assert hist.matching(s, int(round(tap.t_s * 1000)) - 30), (s, tap.sim.truth)
            tru = tap.sim.truth
        assert s.t_host_s == pytest.approx(tap.t_s, abs=0.011)
        checked += 1
        speed_max = max(speed_max, math.hypot(*tru.vel_ned_m_s))
    assert checked == 300 and speed_max > 0.5             # it was moving: staleness would show
    assert tap.sim.truth.pos_ned_m[2] < -1.0               # and climbing
    assert link.stats.truth_samples > 100


@pytest.mark.lockstep
def test_ardupilot_truth_switches_to_the_gps_global_origin_when_it_comes():
    """Booting ArduPilot (position after 2 s here): SIM_STATE flows at once, the EKF origin only
    with the position. Until then nothing can be placed; once GPS_GLOBAL_ORIGIN comes the truth
    is in the autopilot's local frame and equals the true position, not the wandering estimate."""
    tap, tr, link = make("ardupilot", start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=2.0)
    run(tap, tr, link, 1.2)
    link.request_telemetry(50.0, tap.t_s)
    run(tap, tr, link, 0.5)
    assert link.pos_ned_m is None and link.truth is None   # no estimate, no origin: no truth yet
    assert until(tap, tr, link, lambda: link.truth_origin == "gps-global-origin", 6.0), link.truth_origin
    run(tap, tr, link, 0.1)
    assert link.truth.pos_ned_m == pytest.approx(tap.sim.truth.pos_ned_m, abs=POS_TOL_M)
    # and without the origin (dropped from the stream), the same flight anchors to the estimate
    tap2, tr2, link2 = make("ardupilot", start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=2.0)
    tap2.downlink = drop_messages("GPS_GLOBAL_ORIGIN")
    run(tap2, tr2, link2, 1.2)
    link2.request_telemetry(50.0, tap2.t_s)
    assert until(tap2, tr2, link2, lambda: link2.truth is not None, 6.0)
    assert link2.truth_origin == "anchored"


class _Recorder:
    """The FlightRecorder calls the driver makes, kept in lists."""

    def __init__(self):
        self.obs, self.statuses, self.commands = [], [], []

    def observation(self, o):
        self.obs.append(o)

    def status(self, s):
        self.statuses.append(s)

    def command(self, c):
        self.commands.append(c)

    def controller_reset(self, *a):
        pass


class _Filtered:
    """A SimVehicle whose output goes through a byte filter (None: unchanged)."""

    def __init__(self, sim, downlink=None):
        self.sim, self.downlink = sim, downlink

    def __getattr__(self, name):
        return getattr(self.sim, name)

    def advance(self, dt_s: float) -> bytes:
        out = self.sim.advance(dt_s)
        return self.downlink(out) if self.downlink is not None else out


def _fly_ardupilot(drop_imu: bool):
    from offboard.config import load_config
    from sitl.harness.lockstep import fly_lockstep
    from offboard.runtime.machine import MissionParams
    from sitl.camera import SimCamera
    from sitl.server import SimVehicle

    cfg = load_config(None, autopilot="ardupilot")
    veh = _Filtered(SimVehicle("ardupilot", seed=0, start_pos_ned_m=(1.5, -1.0, 0.0), boot_position_delay_s=0.0),
                    drop_messages("RAW_IMU", "SCALED_IMU") if drop_imu else None)
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, 0.0, seed=0)
    rec = _Recorder()
    res = fly_lockstep(veh, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=6.0), autopilot="ardupilot",
                       bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), recorder=rec,
                       max_time_s=20.0, linger_s=0.5)
    sig = [s.extra["hover_sigma"] for s in rec.statuses if "hover_sigma" in (s.extra or {})]
    return res, rec, sig


@pytest.mark.lockstep
def test_ardupilot_raw_imu_reaches_observations_and_the_thrust_estimator():
    res, rec, sig = _fly_ardupilot(drop_imu=False)
    assert res.to_json()["setpoints_sent"] > 300, res.summary["message"]
    flying = [o for o in rec.obs if o.pos_ned_m is not None and o.pos_ned_m[2] < -1.0]
    acc = [o.accel_frd_m_s2 for o in flying if o.accel_frd_m_s2 is not None]
    assert len(flying) > 300 and len(acc) > 0.9 * len(flying)
    mean_z = sum(a[2] for a in acc) / len(acc)
    assert mean_z == pytest.approx(-9.8, abs=1.0)         # hovering: about -g along body z (FRD)
    assert len(sig) > 300 and sig[-1] < 0.5 * sig[0], (sig[0], sig[-1])   # the IMU taught it
    # the same flight without RAW_IMU: nothing attached, the estimator learns nothing
    res2, rec2, sig2 = _fly_ardupilot(drop_imu=True)
    assert all(o.accel_frd_m_s2 is None for o in rec2.obs)
    assert len(sig2) > 300 and sig2[-1] >= sig2[0] * 0.999, (sig2[0], sig2[-1])


@pytest.mark.realtime
def test_fly_against_offboard_sitl_is_judged_by_sim_truth(tmp_path):
    """Issue 9: `offboard fly` against `offboard sitl` (a separate process, PX4 over UDP
    loopback) reports position_source = sim-truth: the link's HIL_STATE_QUATERNION truth."""
    import json

    from offboard.cli import main

    port = free_port("udp")  # and port + 40 (sitl sends from it)
    sitl = subprocess.Popen([sys.executable, "-c", "import sys; from offboard.cli import main; sys.exit(main(sys.argv[1:]))",
                             "sitl", "--autopilot", "px4", "--port", str(port), "--duration", "60"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = sitl.stdout.readline()                     # "sitl px4: sending from UDP ..." once it is up
        assert "sending from" in line, line
        out = tmp_path / "fly.json"
        rc = main(["fly", "--connect", f"udpin:127.0.0.1:{port}", "--autopilot", "px4", "--no-log", "--takeoff", "3",
                   "--camera", "virtual", "--target-ned", "0,0,0", "--duration", "20", "--json", str(out)])
    finally:
        # Ctrl-C, as its help says ("0: until Ctrl-C"): `offboard sitl` notes a SIGTERM but only
        # stops at the end of --duration, which made every run wait 10 s for the kill (not this
        # test's subject: a stop that takes longer still ends in the kill)
        sitl.send_signal(signal.SIGINT)
        try:
            sitl.wait(timeout=10)
        except subprocess.TimeoutExpired:
            sitl.kill()
            sitl.wait()
        sitl.stdout.close()
    s = json.loads(out.read_text())
    print({k: s.get(k) for k in ("outcome", "position_source", "final_error_m", "estimate_error_m", "wall_time_s")})
    assert s["position_source"] == "sim-truth", s
    assert rc == 0 and s["outcome"] == "converged", s["message"]
    assert s["final_error_m"] < 0.05 and s["estimate_error_m"] is not None
