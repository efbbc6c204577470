"""The flavours' estimate errors (sitl.estimate_error): "recorded" errs as the real SITLs'
recordings do, by the same statistics code (sitl.harness.estimate_stats) on both; "none" and
"position" leave velocity and heading exact."""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest

from offboard.frames import quat_to_euler
from sitl.estimate_error import PX4_RECORDED, EstimateError
from sitl.harness.estimate_stats import error_rows, fly_recorded_way, pooled_statistics, statistics
from sitl.server import SimVehicle
from tests.real_sitl import real_tlog, require_recordings

SEEDS = (0, 1, 2)
FACTOR = 1.5
# recording -> (flavour, sim seconds from boot to the mission's start, as the recording was flown)
FLIGHTS = {
    "px4-1.18-sih-from-boot": ("px4", 3.0),
    "px4-1.18-sih-60s-after-boot": ("px4", 60.0),
    "arducopter-4.7dev-from-boot": ("ardupilot", 1.0),
}
# the wander's time scale is one property of a flavour's filter: held against the mean over all
# its recordings (one 60 s recording's autocorrelation scatters by more than the factor)
WANDER_RECORDINGS = {"px4": ("px4-1.18-sih-from-boot", "px4-1.18-sih-60s-after-boot", "px4-1.18-sih-from-boot-pbvs",
                             "px4-1.18-sih-from-boot-ibvs"),
                     "ardupilot": ("arducopter-4.7dev-from-boot", "arducopter-4.7dev-from-boot-pbvs",
                                   "arducopter-4.7dev-pilot-takeover")}


def _recording_rows(name: str, tmp: Path) -> list:
    return error_rows(real_tlog(name, tmp))


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    require_recordings()
    tmp = tmp_path_factory.mktemp("real-sitl")
    names = set(FLIGHTS) | {n for ns in WANDER_RECORDINGS.values() for n in ns}
    return {n: statistics(_recording_rows(n, tmp)) for n in names}


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """Each recording's flight flown on its flavour with the recorded errors, seeds pooled."""
    tmp = tmp_path_factory.mktemp("flavour-flights")
    cache: dict = {}

    def get(name: str) -> dict:
        if name not in cache:
            ap, after = FLIGHTS[name]
            cache[name] = pooled_statistics([error_rows(fly_recorded_way(ap, after, s, tmp)) for s in SEEDS])
        return cache[name]
    return get


def _within(sim: float, rec: float) -> bool:
    return rec / FACTOR <= sim <= rec * FACTOR


@pytest.mark.slow
@pytest.mark.xdist_group("estimate-errors")  # one worker: the module-scoped recordings are read once
@pytest.mark.parametrize("name", sorted(FLIGHTS))
def test_recorded_errors_match_the_recordings(name, recordings, flown):
    rec, sim = recordings[name], flown(name)
    bad = [f"{q} {k}: flavour {sim[q][k]:.3f} vs recorded {rec[q][k]:.3f}"
           for q in ("vel_h_m_s", "pos_h_m", "yaw_deg") for k in ("median", "p90")
           if not _within(sim[q][k], rec[q][k])]
    ap = FLIGHTS[name][0]
    wander_rec = sum(recordings[n]["wander_s"] for n in WANDER_RECORDINGS[ap]) / len(WANDER_RECORDINGS[ap])
    if not _within(sim["wander_s"], wander_rec):
        bad.append(f"wander_s: flavour {sim['wander_s']:.2f} vs recorded mean {wander_rec:.2f}")
    assert not bad, "; ".join(bad)


@pytest.mark.parametrize("mode", ["none", "position"])
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_velocity_and_heading_exact_unless_recorded(mode, autopilot):
    sim = SimVehicle(autopilot, seed=3, estimate_errors=mode, boot_position_delay_s=0.0)
    sim.advance(5.0)
    x = sim.vehicle.body.x
    lp = sim.telemetry.build("LOCAL_POSITION_NED", 5_000_000)
    aq = sim.telemetry.build("ATTITUDE_QUATERNION", 5_000_000)
    assert (lp.vx, lp.vy, lp.vz) == pytest.approx((x[3], x[4], x[5]), abs=1e-6)
    assert (aq.q1, aq.q2, aq.q3, aq.q4) == pytest.approx((x[6], x[7], x[8], x[9]), abs=1e-6)
    w = sim.ap.wander
    if mode == "none":
        assert (lp.x, lp.y, lp.z) == pytest.approx((x[0], x[1], x[2]), abs=1e-6) and w == [0.0, 0.0, 0.0]


def test_unknown_mode_refused():
    with pytest.raises(ValueError, match="estimate_errors"):
        SimVehicle("px4", estimate_errors="sometimes")


def test_recorded_telemetry_is_truth_plus_the_error():
    """What telemetry reports differs from the body's state by exactly the process's error:
    velocity by vel_ned_m_s, heading (ZYX yaw of the reported quaternion) by heading_rad, roll
    and pitch not at all."""
    sim = SimVehicle("px4", seed=5, estimate_errors="recorded")
    sim.advance(30.0)
    est = sim.ap.estimate
    est.heading_rad = 0.3          # a heading error large enough to see in every component
    x = sim.vehicle.body.x
    lp = sim.telemetry.build("LOCAL_POSITION_NED", sim._t_us)
    aq = sim.telemetry.build("ATTITUDE_QUATERNION", sim._t_us)
    e = est.vel_ned_m_s
    assert (lp.vx - x[3], lp.vy - x[4], lp.vz - x[5]) == pytest.approx(tuple(e), abs=1e-6)
    assert any(abs(v) > 1e-4 for v in e)
    r_t, p_t, y_t = quat_to_euler((x[6], x[7], x[8], x[9]))
    r_e, p_e, y_e = quat_to_euler((aq.q1, aq.q2, aq.q3, aq.q4))
    assert (r_e, p_e) == pytest.approx((r_t, p_t), abs=1e-5)
    assert math.remainder(y_e - y_t, 2 * math.pi) == pytest.approx(0.3, abs=1e-5)


class _Still:
    """A vehicle at rest: the process's excitation is zero."""

    class p:
        pos_wander_std_m = (0.0, 0.0)
        pos_wander_tau_s = 4.0

    class body:
        x = [0.0] * 13
        x[6] = 1.0


def test_recorded_process_has_its_closed_form_stationary_spread():
    """At rest (no heading kick), with the heading's coupling set aside: the velocity error's
    stationary std is sigma, the position's sigma tau_p sqrt(tau_v / (tau_p + tau_v)) (the
    variance of a first-order lag of a Gauss-Markov process), within sampling error."""
    est = EstimateError("recorded", "px4", _Still(), random.Random(11))
    m = PX4_RECORDED
    dt, n = 0.01, 400_000
    vs, ps = [], []
    for k in range(n):
        est.heading_rad = 0.0           # no coupling: the stationary spread of the base process
        est.heading_rate_rad_s = 0.0
        est.step(dt, 1000.0)
        if k % 10 == 0:
            vs.append(est.vel_ned_m_s[1])
            ps.append(est.pos_ned_m[1])
    sd_v = math.sqrt(sum(v * v for v in vs) / len(vs))
    sd_p = math.sqrt(sum(p * p for p in ps) / len(ps))
    sig = m.vel_std_m_s[1]
    assert sd_v == pytest.approx(sig, rel=0.15)
    assert sd_p == pytest.approx(sig * m.pos_tau_s * math.sqrt(m.vel_tau_s / (m.pos_tau_s + m.vel_tau_s)), rel=0.15)
