"""ArduPilot boots like the real one (position ~40 s after boot, pre-arm ~25 s) and its modes with
no RC (LOITER descends, BRAKE and GUIDED hold); PX4's offboard loss with RC present."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.server import SimVehicle
from tests.sitl.helpers import Client, ap_airborne, height, px4_airborne

pytestmark = pytest.mark.lockstep
ACC, FAILED = 0, 4


def _texts(c: Client) -> list[str]:
    return [m.text for m in c.msgs if m.get_type() == "STATUSTEXT"]


def test_ardupilot_boot_waits_for_position_then_arms_and_takes_off():
    sim = SimVehicle("ardupilot", boot_position_delay_s=8.0)     # 40 s by default; 8 s here
    c = Client(sim)
    for mid in (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_GPS_RAW_INT,
                mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT, mav.MAVLINK_MSG_ID_SYS_STATUS):
        assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 200000) == ACC
    c.run(1.5)
    assert "PreArm: EKF3 waiting for GPS" in _texts(c)
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == FAILED              # STABILIZE, t < 5 s
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4) == FAILED                    # GUIDED needs position
    assert "Mode change failed: GUIDED requires position" in _texts(c)
    assert c.last("GPS_RAW_INT").fix_type < 3 and not c.last("EKF_STATUS_REPORT").flags & 16
    assert not c.last("SYS_STATUS").onboard_control_sensors_health & 0x1000_0000
    c.run(4.5)                                                               # t = 6 s: pre-arm passed
    assert c.last("GPS_RAW_INT").fix_type == 3
    assert c.last("SYS_STATUS").onboard_control_sensors_health & 0x1000_0000
    assert c.last("LOCAL_POSITION_NED") is None                              # no position yet
    c.run(2.5)                                                               # t = 8.5 s
    assert {"EKF3 IMU0 is using GPS", "EKF3 IMU0 origin set"} <= set(_texts(c))
    assert c.last("GPS_GLOBAL_ORIGIN") is not None                           # sent when set
    assert c.last("EKF_STATUS_REPORT").flags & 16 and c.last("LOCAL_POSITION_NED") is not None
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4) == ACC
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACC
    assert c.cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == ACC
    c.run(5.0)
    assert height(sim) == pytest.approx(2.0, abs=0.15)


def test_ardupilot_default_boot_is_forty_seconds_and_px4_has_its_position_at_once():
    ap = Client(SimVehicle("ardupilot"))
    assert ap.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 100000) == ACC
    ap.run(39.5)
    assert ap.last("LOCAL_POSITION_NED") is None
    ap.run(1.0)
    assert ap.last("LOCAL_POSITION_NED") is not None
    px = Client(SimVehicle("px4"))
    px.run(0.1)
    assert px.last("LOCAL_POSITION_NED") is not None


def test_ardupilot_loiter_with_no_rc_descends_and_lands():
    sim, c = ap_airborne(alt=3.0)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 5) == ACC          # LOITER
    c.run(5.0)
    assert sim.landed and not sim.crashed and height(sim) < 0.05


@pytest.mark.parametrize("mode_num", [17, 4])                   # BRAKE, GUIDED (no setpoints)
def test_ardupilot_brake_and_guided_hold_position_and_height_with_no_rc(mode_num):
    sim, c = ap_airborne(alt=3.0)
    c.run(3.0)
    if mode_num != 4:
        assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, mode_num) == ACC
    c.run(1.0)
    p0 = sim.truth.pos_ned_m
    for _ in range(20):                                         # 10 s, every 0.5 s
        c.run(0.5)
        p = sim.truth.pos_ned_m
        assert max(abs(a - b) for a, b in zip(p, p0)) < 0.05
    assert sim.armed and not sim.landed


def test_ardupilot_loiter_holds_with_rc_present_and_rc_channels_say_so():
    sim, c = ap_airborne(alt=3.0, rc_present=True)
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_RC_CHANNELS, 100000) == ACC
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 5) == ACC
    c.run(10.0)
    assert height(sim) == pytest.approx(3.0, abs=0.1)
    rc = c.last("RC_CHANNELS")
    assert rc.chancount == 8 and rc.rssi == 255 and rc.chan3_raw == 1500
    # no transmitter: the SITL's own RC input, as the real 4.7-dev SITL reports it
    _, c2 = ap_airborne()
    assert c2.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_RC_CHANNELS, 100000) == ACC
    c2.run(0.5)
    rc2 = c2.last("RC_CHANNELS")
    assert rc2.chancount == 8 and rc2.rssi == 255 and rc2.chan3_raw == 1000


def test_px4_streams_rc_channels_and_offboard_loss_follows_com_obl_rc_act_only_with_rc():
    sim, c = px4_airborne(rc_present=True)
    c.run(0.5)
    assert c.last("RC_CHANNELS").rssi == 255
    c.stream(1.5, thrust=0.476)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC
    c.stream(0.5, thrust=0.476)
    c.run(2.0)
    assert sim.mode_name == "POSCTL"                           # COM_OBL_RC_ACT 0: Position
    sim2, c2 = px4_airborne()
    c2.run(0.5)
    assert c2.last("RC_CHANNELS") is None                      # no RC: PX4 sends none
    sim2.pilot_set_mode("POSCTL")                              # a pilot (with an RC) takes over
    c2.run(0.5)
    assert c2.last("RC_CHANNELS").rssi == 255
