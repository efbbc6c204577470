"""Ground truth on request (HIL_STATE_QUATERNION / SIM_STATE / GPS_GLOBAL_ORIGIN) and the IMUs."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.geodesy import EARTH_RADIUS_M, HOME_ALT_AMSL_M, HOME_LAT_DEG, HOME_LON_DEG
from sitl.server import SimVehicle

from tests.sitl.helpers import Client, ap_airborne, px4_airborne

pytestmark = pytest.mark.lockstep
ACC, DENIED = 0, 2


def _ned_of(lat_e7: int, lon_e7: int, origin) -> tuple[float, float]:
    lat0, lon0 = origin
    n = math.radians(lat_e7 * 1e-7 - lat0) * EARTH_RADIUS_M
    e = math.radians(lon_e7 * 1e-7 - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return n, e


def _origin(c: Client) -> tuple[float, float]:
    assert c.cmd(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN) == ACC
    o = c.last("GPS_GLOBAL_ORIGIN")
    assert o.altitude == round(HOME_ALT_AMSL_M * 1000)
    return o.latitude * 1e-7, o.longitude * 1e-7


def test_px4_hil_state_quaternion_is_truth_while_the_estimate_wanders():
    sim, c = px4_airborne(seed=2)
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 20000) == ACC
    origin = _origin(c)
    assert origin == pytest.approx((HOME_LAT_DEG, HOME_LON_DEG), abs=1e-7)
    c.msgs.clear()
    worst_est = 0.0
    for _ in range(100):                       # 20 s of loiter, one check every 0.2 s
        c.run(0.2)
        hs, lp = c.last("HIL_STATE_QUATERNION"), c.last("LOCAL_POSITION_NED")
        tr = sim.truth
        n, e = _ned_of(hs.lat, hs.lon, origin)
        assert n == pytest.approx(tr.pos_ned_m[0], abs=0.03) and e == pytest.approx(tr.pos_ned_m[1], abs=0.03)
        assert HOME_ALT_AMSL_M - hs.alt / 1000.0 == pytest.approx(tr.pos_ned_m[2], abs=0.03)
        assert hs.attitude_quaternion == pytest.approx(list(tr.q_wxyz), abs=0.02)
        assert (hs.vx, hs.vy, hs.vz) == pytest.approx([v * 100 for v in tr.vel_ned_m_s], abs=30)
        worst_est = max(worst_est, math.hypot(lp.x - tr.pos_ned_m[0], lp.y - tr.pos_ned_m[1]))
    rate = sum(1 for m in c.msgs if m.get_type() == "HIL_STATE_QUATERNION") / 20.0
    assert rate == pytest.approx(50, abs=2)
    # the autopilot's estimate differs from truth like PX4 SIH's (+-0.6 m): judging by truth matters
    assert 0.1 < worst_est < 1.5


def test_px4_estimate_equals_truth_when_the_wander_is_off():
    sim, c = px4_airborne(seed=2, pos_wander_std_m=(0.0, 0.0))
    c.run(2.0)
    lp, tr = c.last("LOCAL_POSITION_NED"), sim.truth
    assert (lp.x, lp.y, lp.z) == pytest.approx(tr.pos_ned_m, abs=0.05)   # 33 ms old at most


def test_ardupilot_sim_state_is_truth_and_px4_has_none():
    sim, c = ap_airborne(seed=1)
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_SIM_STATE, 20000) == ACC
    origin = _origin(c)
    c.run(1.0)
    ss, tr = c.last("SIM_STATE"), sim.truth
    n, e = _ned_of(ss.lat_int, ss.lon_int, origin)
    assert (n, e) == pytest.approx(tr.pos_ned_m[:2], abs=0.05)
    assert ss.lat == pytest.approx(ss.lat_int * 1e-7, abs=1e-5)        # degrees, float32
    assert HOME_ALT_AMSL_M - ss.alt == pytest.approx(tr.pos_ned_m[2], abs=0.02)
    assert (ss.q1, ss.q2, ss.q3, ss.q4) == pytest.approx(list(tr.q_wxyz), abs=0.02)
    assert (ss.vn, ss.ve, ss.vd) == pytest.approx(list(tr.vel_ned_m_s), abs=0.1)
    # each flavour sends only its own simulator's truth
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 20000) == DENIED
    p = Client(SimVehicle("px4"))
    assert p.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_SIM_STATE, 20000) == DENIED


def test_px4_highres_imu_is_specific_force_frd_at_50_hz():
    sim, c = px4_airborne(seed=0, accel_noise_std_m_s2=(0.0, 0.0, 0.0))
    c.msgs.clear()
    c.run(2.0)
    imu = [m for m in c.msgs if m.get_type() == "HIGHRES_IMU"]
    assert len(imu) == pytest.approx(100, abs=2)                        # default stream, 50 Hz
    zs = [m.zacc for m in imu]
    assert sum(zs) / len(zs) == pytest.approx(-9.81, abs=0.3)          # hover: -g along body z (FRD)
    assert max(abs(m.xacc) for m in imu) < 1.5 and max(abs(m.yacc) for m in imu) < 1.5


def test_ardupilot_raw_and_scaled_imu_in_milli_g_on_request():
    sim, c = ap_airborne(seed=0)
    c.run(1.0)
    assert not any(m.get_type() in ("RAW_IMU", "SCALED_IMU") for m in c.msgs)   # only on request
    for mid in (mav.MAVLINK_MSG_ID_RAW_IMU, mav.MAVLINK_MSG_ID_SCALED_IMU):
        assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 20000) == ACC
    c.msgs.clear()
    c.run(1.0)
    raw = [m for m in c.msgs if m.get_type() == "RAW_IMU"]
    sc = [m for m in c.msgs if m.get_type() == "SCALED_IMU"]
    assert len(raw) == pytest.approx(50, abs=2) and len(sc) == pytest.approx(50, abs=2)
    for m in raw + sc:
        assert m.zacc == pytest.approx(-1000, abs=60)                  # 1 g up-force = -1000 mG on z
        assert abs(m.xacc) < 60 and abs(m.yacc) < 60
    assert sc[-1].time_boot_ms == pytest.approx(sim.t_s * 1000, abs=25)
