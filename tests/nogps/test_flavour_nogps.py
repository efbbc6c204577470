"""The ArduPilot flavour without a GPS (SimOptions.gps False, sitl.nogps): what the real
ArduCopter does with nogps.parm, message by message, judged by pymavlink decoding its bytes."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.server import SimVehicle
from tests.sitl.helpers import Client, height

pytestmark = pytest.mark.lockstep
ACC, FAILED = 0, 4
GUIDED, LOITER, RTL, LAND, BRAKE, ALT_HOLD, GUIDED_NOGPS = 4, 5, 6, 9, 17, 2, 20
POSITION_MSGS = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "GPS_GLOBAL_ORIGIN", "HOME_POSITION", "ODOMETRY")
ASKED = (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
         mav.MAVLINK_MSG_ID_HOME_POSITION, mav.MAVLINK_MSG_ID_GPS_RAW_INT, mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
         mav.MAVLINK_MSG_ID_SYS_STATUS, mav.MAVLINK_MSG_ID_AHRS2, mav.MAVLINK_MSG_ID_VFR_HUD,
         mav.MAVLINK_MSG_ID_SCALED_PRESSURE, mav.MAVLINK_MSG_ID_ATTITUDE)


def _texts(c: Client) -> list[str]:
    return [m.text for m in c.msgs if m.get_type() == "STATUSTEXT"]


def _client(**kw) -> Client:
    c = Client(SimVehicle("ardupilot", gps=False, **kw))
    for mid in ASKED:
        assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 100000) == ACC
    return c


def _count(c: Client, mtype: str) -> int:
    return sum(1 for m in c.msgs if m.get_type() == mtype)


def test_boot_aligns_in_five_seconds_and_never_has_a_position():
    c = _client()
    c.run(2.0)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, GUIDED_NOGPS) == ACC
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == FAILED          # before the alignment
    assert "PreArm: AHRS: EKF3 still initialising" in _texts(c)
    c.run(3.5)                                                           # t ~ 5.7 s
    assert "EKF3 IMU0 MAG0 initial yaw alignment complete" in _texts(c)
    c.run(60.0)                                                          # far past the GPS boot's 40 s
    for name in POSITION_MSGS:
        assert _count(c, name) == 0, name
    gps = c.last("GPS_RAW_INT")
    assert gps.fix_type == 0 and gps.satellites_visible == 0 and gps.lat == 0
    ekf = c.last("EKF_STATUS_REPORT").flags
    assert ekf & mav.EKF_ATTITUDE and ekf & mav.EKF_POS_VERT_ABS and ekf & mav.EKF_CONST_POS_MODE
    assert not ekf & (mav.EKF_POS_HORIZ_REL | mav.EKF_POS_HORIZ_ABS | mav.EKF_VELOCITY_HORIZ)
    s = c.last("SYS_STATUS")
    assert not s.onboard_control_sensors_present & mav.MAV_SYS_STATUS_SENSOR_GPS
    assert s.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK   # STABILIZE arms
    assert c.last("VFR_HUD").alt == 0.0                                  # no location without an origin
    assert c.last("AHRS2").altitude == pytest.approx(0.0, abs=0.05) and c.last("AHRS2").lat == 0


def test_modes_that_need_a_position_refuse_to_arm_and_to_be_entered_armed():
    c = _client(boot_position_delay_s=1.0)                               # aligned after 1 s here
    c.run(1.5)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, GUIDED) == ACC              # disarmed: any mode
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == FAILED
    assert "PreArm: AHRS: waiting for home" in _texts(c)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, LOITER) == ACC
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == FAILED
    for mode in (ALT_HOLD, GUIDED_NOGPS):                                # these arm
        assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, mode) == ACC
        assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACC
        assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0) == ACC
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACC             # GUIDED_NOGPS, armed
    assert c.cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == FAILED   # GUIDED's takeoff only
    for mode in (GUIDED, LOITER, RTL, BRAKE):
        assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, mode) == FAILED
    assert {f"Mode change to {m} failed: requires position" for m in ("GUIDED", "LOITER", "RTL", "BRAKE")} \
        <= set(_texts(c))
    assert c.sim.mode_name == "GUIDED_NOGPS"


def test_guided_nogps_climbs_on_thrust_the_baro_sees_it_and_land_lands_without_a_position():
    c = _client(boot_position_delay_s=1.0, params={"GUID_OPTIONS": 8})  # thrust = throttle
    c.run(1.5)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, GUIDED_NOGPS) == ACC
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACC
    c.stream(1.5, thrust=0.45)
    c.stream(1.0, thrust=0.36)
    h = height(c.sim)
    assert h > 1.0
    assert c.last("AHRS2").altitude == pytest.approx(h, abs=0.05)        # the baro's height
    truth_climb = -c.sim.truth.vel_ned_m_s[2]
    assert c.last("VFR_HUD").climb == pytest.approx(truth_climb, abs=0.3)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, LAND) == ACC
    c.run(25.0)
    assert c.sim.landed and not c.sim.armed
    assert _count(c, "LOCAL_POSITION_NED") == 0 and _count(c, "GLOBAL_POSITION_INT") == 0


def test_with_gps_the_flavour_is_unchanged_by_the_option():
    a, b = Client(SimVehicle("ardupilot", seed=3)), Client(SimVehicle("ardupilot", seed=3, gps=True))
    for c in (a, b):
        for mid in ASKED:
            c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 100000)
    assert a.sim.advance(45.0) == b.sim.advance(45.0)
