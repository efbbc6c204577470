"""Decoding of ground truth and IMU specific force by the pymavlink
link: the messages are built here with pymavlink (from the SITL's true state, as the real SITLs
send them, or with chosen values), and the SITL's own frames of those types are removed from
its stream (`drop_messages`), so the hand-built ones are all the link decodes. The SITL's own
streams, end to end: tests/link/test_truth_end_to_end.py."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link.truth import geodetic_to_ned, ned_to_geodetic
from tests.link.helpers import drop_messages, make, run

LAT0, LON0, ALT0 = 47.397742, 8.545594, 488.0
TRUTH_TYPES = ("HIL_STATE_QUATERNION", "SIM_STATE", "GPS_GLOBAL_ORIGIN")
VEH = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)  # packets "from the vehicle"


def pack(msg) -> bytes:
    b = bytes(msg.pack(VEH))
    VEH.seq = (VEH.seq + 1) % 256
    return b


@pytest.mark.unit
def test_flat_earth_geodesy():
    n, e, d = geodetic_to_ned(LAT0 + 1e-5, LON0 + 1e-5, ALT0 + 2.0, LAT0, LON0, ALT0)
    assert n == pytest.approx(1.11319, abs=1e-4)                      # 1e-5 deg of latitude
    assert e == pytest.approx(1.11319 * math.cos(math.radians(LAT0)), abs=1e-4)
    assert d == pytest.approx(-2.0)
    for p in ((3.2, -4.5, -2.0), (0.0, 0.0, 0.0), (-50.0, 80.0, 1.0)):
        assert geodetic_to_ned(*ned_to_geodetic(p, LAT0, LON0, ALT0), LAT0, LON0, ALT0) == pytest.approx(p, abs=1e-6)
    # across the antimeridian: 2e-5 deg east, not 360 deg west
    assert geodetic_to_ned(0.0, -179.99999, 0.0, 0.0, 179.99999, 0.0)[1] == pytest.approx(2.2264, abs=1e-3)


def _hil(sim, t_ms_offset=0):
    tr = sim.truth
    lat, lon, alt = ned_to_geodetic(tr.pos_ned_m, LAT0, LON0, ALT0)
    v = tr.vel_ned_m_s
    return mavlink.MAVLink_hil_state_quaternion_message(
        int(sim.t_s * 1e6) + t_ms_offset, tr.q_wxyz, 0.0, 0.0, 0.0, int(round(lat * 1e7)), int(round(lon * 1e7)),
        int(round(alt * 1000)), int(v[0] * 100), int(v[1] * 100), int(v[2] * 100), 0, 0, 0, 0, 0)


def _origin():
    return mavlink.MAVLink_gps_global_origin_message(int(LAT0 * 1e7), int(LON0 * 1e7), int(ALT0 * 1000))


@pytest.mark.lockstep
def test_px4_truth_about_the_gps_global_origin():
    tap, tr, link = make("px4", start_pos_ned_m=(2.0, -1.0, 0.0))
    tap.downlink = drop_messages(*TRUTH_TYPES)
    run(tap, tr, link, 1.1)
    link.request_telemetry(50.0, tap.t_s)
    asked = [m for m in tap.sent("COMMAND_LONG") if m.command == 511]
    assert 115 in {int(m.param1) for m in asked}                        # HIL_STATE_QUATERNION requested
    assert any(m.command == 512 and int(m.param1) == 49 for m in tap.sent("COMMAND_LONG"))  # and the origin
    run(tap, tr, link, 0.2, extra=pack(_origin()) + pack(_hil(tap.sim)))
    s = link.truth
    assert s is not None and link.truth_origin == "gps-global-origin"
    assert s.pos_ned_m == pytest.approx((2.0, -1.0, 0.0), abs=0.02)     # 1e-7 deg quantisation
    assert s.t_s == pytest.approx(1.1, abs=0.02) and s.t_host_s == pytest.approx(1.11, abs=0.011)
    assert s.q_wxyz == pytest.approx(tap.sim.truth.q_wxyz, abs=1e-6)


@pytest.mark.lockstep
def test_truth_without_origin_is_anchored_to_the_estimate_and_absurd_truth_is_dropped():
    tap, tr, link = make("px4")
    tap.downlink = drop_messages(*TRUTH_TYPES)       # no origin comes: the link must anchor
    run(tap, tr, link, 1.1)
    link.request_telemetry(50.0, tap.t_s)
    run(tap, tr, link, 0.3)
    est = link.pos_ned_m
    run(tap, tr, link, 0.01, extra=pack(_hil(tap.sim)))
    assert link.truth_origin == "anchored"
    assert link.truth.pos_ned_m == pytest.approx(link.pos_ned_m, abs=0.05)  # the estimate of that moment
    good = link.truth
    bad = _hil(tap.sim)
    bad.attitude_quaternion = [2.0, 0.0, 0.0, 0.0]
    run(tap, tr, link, 0.01, extra=pack(bad))
    assert link.truth is good and est is not None


@pytest.mark.lockstep
def test_ardupilot_sim_state_with_integer_lat_lon():
    tap, tr, link = make("ardupilot", start_pos_ned_m=(-1.0, 0.5, 0.0), boot_position_delay_s=0.0)
    tap.downlink = drop_messages(*TRUTH_TYPES)
    run(tap, tr, link, 1.2)
    link.request_telemetry(50.0, tap.t_s)
    asked = {int(m.param1) for m in tap.sent("COMMAND_LONG") if m.command == 511}
    assert {108, 27} <= asked                                           # SIM_STATE, RAW_IMU
    run(tap, tr, link, 0.2)
    tru = tap.sim.truth
    lat, lon, alt = ned_to_geodetic(tru.pos_ned_m, LAT0, LON0, ALT0)
    q = tru.q_wxyz
    ss = mavlink.MAVLink_sim_state_message(q[0], q[1], q[2], q[3], 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                           lat, lon, alt, 0, 0, 0.1, -0.2, 0.3,
                                           int(round(lat * 1e7)), int(round(lon * 1e7)))
    run(tap, tr, link, 0.02, extra=pack(_origin()) + pack(ss))
    s = link.truth
    assert s is not None and s.pos_ned_m == pytest.approx(tru.pos_ned_m, abs=0.02)
    assert s.vel_ned_m_s == pytest.approx((0.1, -0.2, 0.3))
    assert s.t_s == pytest.approx(link.asm.newest_t_s, abs=0.05)      # no time stamp: the estimate's


@pytest.mark.lockstep
def test_px4_highres_imu_is_attached_to_observations():
    tap, tr, link = make("px4")
    run(tap, tr, link, 1.1)
    link.request_telemetry(100.0, tap.t_s)
    obs = run(tap, tr, link, 1.0)
    with_acc = [o for o in obs if o.accel_frd_m_s2 is not None]
    assert len(with_acc) > 0.9 * len(obs) > 50
    # on the ground: -g along body z; the mean of the samples, as one carries the flavour's noise (sd ~1 m/s^2)
    mean_z = sum(o.accel_frd_m_s2[2] for o in with_acc) / len(with_acc)
    assert mean_z == pytest.approx(-9.80665, abs=0.4)


@pytest.mark.lockstep
def test_ardupilot_raw_imu_in_mg_and_stale_imu_not_attached():
    tap, tr, link = make("ardupilot", boot_position_delay_s=0.0)
    tap.downlink = drop_messages("RAW_IMU", "SCALED_IMU")
    run(tap, tr, link, 1.2)
    link.request_telemetry(100.0, tap.t_s)
    run(tap, tr, link, 0.2)
    t_us = int(tap.t_s * 1e6)
    raw = mavlink.MAVLink_raw_imu_message(t_us, 10, -20, -1000, 0, 0, 0, 0, 0, 0)
    obs = run(tap, tr, link, 0.03, extra=pack(raw))
    acc = [o.accel_frd_m_s2 for o in obs if o.accel_frd_m_s2 is not None]
    assert acc and acc[0] == pytest.approx((0.0980665, -0.196133, -9.80665))
    later = run(tap, tr, link, 0.2)                                    # that IMU sample is now too old
    assert later and later[-1].accel_frd_m_s2 is None
