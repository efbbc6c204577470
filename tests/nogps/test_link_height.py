"""The link without a GPS, on messages pymavlink encodes by hand (an ArduCopter as its source
sends them without GPS): the observation's height is AHRS2's, its vertical speed VFR_HUD's
climb, nothing horizontal is made up as an estimate; position messages are counted; the
estimator is asked for attitude and height only."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from offboard.link.base import EstimatorStatus
from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from offboard.runtime.estimator_ready import estimator_waits

pytestmark = pytest.mark.unit
NO_GPS = mav.MAVLink_gps_raw_int_message(0, 0, 0, 0, 0, 65535, 65535, 0, 0, 0)
NO_FIX = mav.MAVLink_gps_raw_int_message(0, 1, 0, 0, 0, 65535, 65535, 0, 0, 0)


class Autopilot:
    def __init__(self):
        self.enc = mav.MAVLink(None, 1, 1)
        self.tr = MemoryTransport(lambda b: None)
        self.link = PymavlinkLink(self.tr, vel_max_age_s=0.5)
        self.t = 0.0

    def send(self, *msgs) -> list:
        self.tr.feed(b"".join(m.pack(self.enc) for m in msgs))
        return self.link.poll(self.t)

    def heartbeat(self, armed: bool = False):
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, 20, 3, 3)

    def attitude(self, t_s: float):
        self.t = t_s
        return mav.MAVLink_attitude_quaternion_message(int(t_s * 1000), 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_no_gps_observations_carry_the_baro_height_and_climb_only():
    ap = Autopilot()
    ap.send(ap.heartbeat())
    assert ap.send(ap.attitude(1.0)) == []                               # nothing to pair with yet
    ap.send(NO_GPS)
    ap.send(ap.attitude(3.9), NO_GPS)
    assert not ap.link.no_position                                       # not for 3 s yet
    ap.send(ap.attitude(4.1), NO_GPS)
    assert ap.link.no_position
    ap.send(mav.MAVLink_vfr_hud_message(0.0, 0.0, 90, 40, 0.0, 0.7),           # alt 0: no location
            mav.MAVLink_ahrs2_message(0.0, 0.0, 0.0, 2.25, 0, 0))
    obs = ap.send(ap.attitude(4.12))
    assert len(obs) == 1
    o = obs[0]
    assert o.pos_ned_m == (0.0, 0.0, -2.25) and o.vel_ned_m_s == pytest.approx((0.0, 0.0, -0.7))
    assert ap.link.stats.position_messages == 0


def test_a_gps_means_no_baro_estimate_and_position_messages_are_counted():
    ap = Autopilot()
    ap.send(ap.heartbeat(), mav.MAVLink_gps_raw_int_message(0, 3, 1, 1, 0, 70, 110, 0, 0, 10))
    assert not ap.link.no_position
    ap.send(ap.attitude(1.0), mav.MAVLink_vfr_hud_message(0.0, 0.0, 90, 40, 0.0, 0.7),
            mav.MAVLink_ahrs2_message(0.0, 0.0, 0.0, 2.25, 0, 0))
    assert ap.send(ap.attitude(1.02)) == []                              # AHRS2 is no estimate then
    ap.send(mav.MAVLink_local_position_ned_message(1030, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3),
            mav.MAVLink_global_position_int_message(1030, 0, 0, 0, 0, 0, 0, 0, 0),
            mav.MAVLink_odometry_message(1030, 1, 12, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0,
                                         [0.0] * 21, [0.0] * 21))
    assert ap.link.stats.position_messages == 3
    o = ap.send(ap.attitude(1.04))[0]
    assert o.pos_ned_m == (1.0, 2.0, -3.0)


def test_without_a_position_the_estimator_is_asked_for_attitude_and_height():
    no_horiz = EstimatorStatus(0.0, "EKF_STATUS_REPORT", 1 | 4 | 32 | 128, 0.02, 0.01, 0.01)
    assert estimator_waits(no_horiz, None, position=False) == []
    assert [k for k, _ in estimator_waits(no_horiz, None)] == ["estimator heading and position"]
    unaligned = EstimatorStatus(0.0, "EKF_STATUS_REPORT", 0, 0.02, 0.01, 0.01)
    (key, text), = estimator_waits(unaligned, None, position=False)
    assert "attitude, height" in text
    # the horizontal position's ratio means nothing without one; the others still count
    assert estimator_waits(EstimatorStatus(0.0, "x", 1 | 32, 0.2, 5.0, 0.1), None, position=False) == []
    assert estimator_waits(EstimatorStatus(0.0, "x", 1 | 32, 1.5, 5.0, 0.1), None, position=False) != []


def test_a_gps_detected_in_the_first_seconds_is_not_taken_for_none():
    ap = Autopilot()
    ap.send(ap.heartbeat(), ap.attitude(0.5), NO_GPS)
    ap.send(ap.attitude(2.0), NO_FIX)                                    # detected: no fix yet
    ap.send(ap.attitude(6.0), NO_FIX)
    assert not ap.link.gps_absent and not ap.link.no_position
