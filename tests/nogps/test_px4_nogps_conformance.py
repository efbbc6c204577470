"""The PX4 flavour without GNSS against the real PX4 1.18 SIH without it (SENS_EN_GPSSIM 0,
SYS_HAS_GPS 0): a trimmed recording of its own traffic (tests/data/real-sitl/px4-nogps.tlog.xz:
boot, OFFBOARD while disarmed, arm on a setpoint stream, a climb on thrust, DO_SET_MODE AUTO.LAND
in flight, its descent to a landing and the disarm). The same questions are asked of both:
which position messages come, what SYS_STATUS and ESTIMATOR_STATUS say, how each command is
answered and what follows."""

from __future__ import annotations

import lzma
import shutil
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.server import SimVehicle
from tests.sitl.helpers import Client, height

pytestmark = pytest.mark.lockstep
RECORDING = Path(__file__).resolve().parents[1] / "data" / "real-sitl" / "px4-nogps.tlog.xz"
POSITION = {"GPS_RAW_INT", "GLOBAL_POSITION_INT", "HOME_POSITION", "GPS_GLOBAL_ORIGIN"}
HORIZ = mav.ESTIMATOR_POS_HORIZ_REL | mav.ESTIMATOR_POS_HORIZ_ABS | mav.ESTIMATOR_VELOCITY_HORIZ


def _facts(msgs: list) -> dict:
    """What a run of the vehicle's messages says (the questions asked of both)."""
    own = [m for m in msgs if m.get_srcSystem() == 1]
    types = {m.get_type() for m in own}
    acks = [(m.command, m.result) for m in own if m.get_type() == "COMMAND_ACK" and m.command in (176, 400)]
    texts = [m.text.rstrip("\t") for m in own if m.get_type() == "STATUSTEXT"]
    hb = [(m.custom_mode >> 16 & 0xFF, m.custom_mode >> 24 & 0xFF, bool(m.base_mode & 128))
          for m in own if m.get_type() == "HEARTBEAT"]
    return {
        "local_position": "LOCAL_POSITION_NED" in types,
        "position_messages": sorted(POSITION & types),
        "gps_present": any(m.onboard_control_sensors_present & mav.MAV_SYS_STATUS_SENSOR_GPS
                           for m in own if m.get_type() == "SYS_STATUS"),
        "horizontal_flags": any(m.flags & HORIZ for m in own if m.get_type() == "ESTIMATOR_STATUS"),
        "acks": acks,
        "descend_text": "Failsafe activated" in texts,
        "landed_in_land": (4, 6, True) in hb and "Disarmed by landing" in texts,
    }


@pytest.fixture(scope="module")
def real(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("real") / "px4-nogps.tlog"
    with lzma.open(RECORDING) as src, open(out, "wb") as dst:
        shutil.copyfileobj(src, dst)
    conn = mavutil.mavlink_connection(str(out), dialect="ardupilotmega")
    msgs = []
    while (m := conn.recv_match()) is not None:
        msgs.append(m)
    return _facts(msgs)


def _flavour() -> dict:
    c = Client(SimVehicle("px4", gps=False))
    for name in ("LOCAL_POSITION_NED", "ESTIMATOR_STATUS", "SYS_STATUS", *POSITION):
        c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(mav, f"MAVLINK_MSG_ID_{name}"), 100000)
    c.run(6.0)
    c.stream(0.5, thrust=0.0)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) is not None             # OFFBOARD, disarmed
    c.stream(1.2, thrust=0.0)
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) is not None
    c.stream(3.0, thrust=0.65)                                           # the real probe's climb
    c.stream(2.0, thrust=0.45)
    assert height(c.sim) > 3.0
    h0, t0 = height(c.sim), c.sim.t_s
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4, 6) is not None           # AUTO.LAND, in flight
    c.run(3.0)
    rate = (h0 - height(c.sim)) / (c.sim.t_s - t0)
    c.run(40.0)
    return {**_facts(c.msgs), "descent_m_s": rate}


def test_the_real_px4_without_gnss_is_what_the_docs_say(real):
    assert real["local_position"] and real["position_messages"] == []
    assert not real["gps_present"] and not real["horizontal_flags"]
    assert real["acks"] == [(176, 0), (400, 0), (176, 0)]               # OFFBOARD, arm, LAND: accepted
    assert real["descend_text"] and real["landed_in_land"]


def test_the_flavour_answers_as_the_real_one(real):
    fl = _flavour()
    for key in ("local_position", "position_messages", "gps_present", "horizontal_flags", "acks",
                "descend_text", "landed_in_land"):
        assert fl[key] == real[key], key
    assert 0.4 < fl["descent_m_s"] < 1.1     # the real descent: 0.5-0.8 m/s from 14 m
