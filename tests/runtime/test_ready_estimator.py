"""Ready means ready for this law: the ready phase waits, saying so, until the autopilot's own
estimator reports a heading and a horizontal position it trusts (ESTIMATOR_STATUS /
EKF_STATUS_REPORT flags and test ratios, SYS_STATUS sensor health); an autopilot that sends no
estimator status is judged by the position estimate and pre-arm checks, after saying so."""

from __future__ import annotations

import math

import pytest

from offboard.config import load_config
from offboard.link.base import EstimatorStatus, SensorHealth
from offboard.runtime.estimator_ready import STATUS_GRACE_S, estimator_waits
from offboard.runtime.machine import MissionParams
from sitl.camera import SimCamera
from sitl.harness.lockstep import fly_lockstep
from sitl.px4 import Px4Autopilot
from sitl.server import SimVehicle

HEALTHY = SensorHealth(0x20_0C02F, 0x201_C02F, 0x1320_C83F)   # PX4 1.18 SIH's SYS_STATUS through a mission


@pytest.mark.unit
def test_the_flags_the_ratios_and_the_sensors_each_hold_readiness():
    ok = EstimatorStatus(0.0, "ESTIMATOR_STATUS", 895, 0.05, 0.02, 0.08)
    assert estimator_waits(ok, HEALTHY) == []
    # at rest PX4 also sets CONST_POS_MODE (vehicle_at_rest): still trusted
    assert estimator_waits(EstimatorStatus(0.0, "ESTIMATOR_STATUS", 1023, 0.05, 0.02, 0.08), HEALTHY) == []
    (key, text), = estimator_waits(EstimatorStatus(0.0, "ESTIMATOR_STATUS", 1 | 4 | 32 | 128, 0.0, 0.0, 0.0), None)
    assert key == "estimator heading and position"
    assert "no horizontal velocity, relative position, absolute position" in text
    (key, text), = estimator_waits(EstimatorStatus(0.0, "EKF_STATUS_REPORT", 895, 0.2, 1.3, math.nan), None)
    assert key == "estimator test ratios" and "horizontal position 1.30" in text   # NaN: not reported
    sick = SensorHealth(HEALTHY.present, HEALTHY.enabled, HEALTHY.health & ~0x4)
    assert estimator_waits(ok, sick) == [("sensor health", "healthy magnetometer (SYS_STATUS)")]
    absent = SensorHealth(HEALTHY.present & ~0x4, HEALTHY.enabled & ~0x4, HEALTHY.health & ~0x4)
    assert estimator_waits(ok, absent) == []     # a sensor the vehicle does not use is not waited for


def _fly_px4(drop_estimator_status: bool = False):
    cfg = load_config(None, autopilot="px4")
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad, seed=0)
    v = SimVehicle("px4", seed=0, start_pos_ned_m=(1.5, -1.0, 0.0))
    if drop_estimator_status:   # older firmware: no ESTIMATOR_STATUS at all
        v.telemetry.builders["ESTIMATOR_STATUS"] = lambda t_us: None
        v.telemetry.fields.pop("ESTIMATOR_STATUS", None)
    waits: list[str] = []
    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=30.0), autopilot="px4",
                     bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), on_wait=waits.append, max_time_s=90.0)
    ready = next(t for t in r.mission.transitions if t.src == "ready")
    return r, waits, ready


@pytest.mark.lockstep
def test_px4_takeoff_waits_for_the_heading_the_flavour_reports_at_boot():
    """The PX4 flavour streams LOCAL_POSITION_NED from boot but has no heading for its first
    BOOT_HEADING_DELAY_S (flags: tilt and height only): the position-only rule would have
    taken off then; the ready phase holds until the flags are full (ESTIMATOR_STATUS at 1 Hz)."""
    r, waits, ready = _fly_px4()
    heading_s = Px4Autopilot.BOOT_HEADING_DELAY_S
    assert heading_s > 1.5   # the telemetry phase alone takes ~1 s: the wait must show
    assert any(w.startswith("waiting for a heading and position the estimator trusts (ESTIMATOR_STATUS flags 165")
               for w in waits), waits
    assert not any("a position estimate" in w for w in waits), waits   # the position flowed all along
    assert ready.dst == "takeoff" and heading_s <= ready.t_vehicle_s <= heading_s + 1.1
    assert "waited for: estimator heading and position" in ready.reason
    assert r.outcome == "converged", r.message


@pytest.mark.lockstep
def test_without_estimator_status_it_says_so_and_falls_back_to_the_position_rule():
    r, waits, ready = _fly_px4(drop_estimator_status=True)
    said = f"no estimator status from the autopilot within {STATUS_GRACE_S:g} s (older firmware?): " \
           "ready by the position estimate and pre-arm checks only"
    assert said in waits, waits
    assert "waiting for the autopilot's estimator status (ESTIMATOR_STATUS / EKF_STATUS_REPORT)" in waits
    tel = next(t for t in r.mission.transitions if t.dst == "ready")
    assert STATUS_GRACE_S <= ready.t_vehicle_s - tel.t_vehicle_s <= STATUS_GRACE_S + 0.1
    assert said in ready.reason and "waited for: estimator status" in ready.reason
    assert r.outcome == "converged", r.message
