"""MAV_CMD_SET_MESSAGE_INTERVAL param2 as PX4 and ArduPilot read it: -1 stops a stream, 0 gives
it back its default rate (none for a stream not sent by default), > 0 is the interval in us.
Rates counted over one second of vehicle (lockstep) time."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.server import SimVehicle
from tests.sitl.helpers import Client

pytestmark = pytest.mark.lockstep
ACC = mav.MAV_RESULT_ACCEPTED
SET = mav.MAV_CMD_SET_MESSAGE_INTERVAL


def _per_second(c: Client, mtype: str) -> int:
    c.run(0.1)                       # a changed stream's first message is one interval on
    c.msgs.clear()
    c.run(1.0)
    return sum(1 for m in c.msgs if m.get_type() == mtype)


def test_px4_minus_one_stops_and_zero_restores_the_onboard_default():
    c = Client(SimVehicle("px4", seed=0))
    att = mav.MAVLINK_MSG_ID_ATTITUDE
    assert _per_second(c, "ATTITUDE") == pytest.approx(100, abs=2)       # PX4's onboard-link default
    assert c.cmd(SET, att, 4000) == ACC and _per_second(c, "ATTITUDE") == pytest.approx(250, abs=2)
    assert c.cmd(SET, att, -1) == ACC and _per_second(c, "ATTITUDE") == 0
    assert c.cmd(SET, att, 0) == ACC and _per_second(c, "ATTITUDE") == pytest.approx(100, abs=2)
    # a stream PX4 does not send by default: 0 stops it again
    hil = mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
    assert c.cmd(SET, hil, 20_000) == ACC and _per_second(c, "HIL_STATE_QUATERNION") == pytest.approx(50, abs=2)
    assert c.cmd(SET, hil, 0) == ACC and _per_second(c, "HIL_STATE_QUATERNION") == 0


def test_px4_zero_restores_rc_channels_when_a_transmitter_is_there():
    c = Client(SimVehicle("px4", seed=0, rc_present=True))
    rc = mav.MAVLINK_MSG_ID_RC_CHANNELS
    base = _per_second(c, "RC_CHANNELS")
    assert base >= 4
    assert c.cmd(SET, rc, -1) == ACC and _per_second(c, "RC_CHANNELS") == 0
    assert c.cmd(SET, rc, 0) == ACC and _per_second(c, "RC_CHANNELS") == base


def test_ardupilot_zero_is_its_stream_rate_default():
    """ArduPilot's stream-rate parameters are 0 on our link: 0 leaves a stream off; the
    HEARTBEAT's default is 1 Hz."""
    c = Client(SimVehicle("ardupilot", seed=0))
    att, hb = mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_HEARTBEAT
    assert c.cmd(SET, att, 10_000, 0) == ACC and _per_second(c, "ATTITUDE") == pytest.approx(100, abs=2)
    assert c.cmd(SET, att, -1, 0) == ACC and _per_second(c, "ATTITUDE") == 0
    assert c.cmd(SET, att, 10_000, 0) == ACC and c.cmd(SET, att, 0, 0) == ACC and _per_second(c, "ATTITUDE") == 0
    assert c.cmd(SET, hb, 100_000, 0) == ACC and _per_second(c, "HEARTBEAT") == pytest.approx(10, abs=1)
    assert c.cmd(SET, hb, 0, 0) == ACC and _per_second(c, "HEARTBEAT") == pytest.approx(1, abs=1)
