"""Malformed and hostile input never stops the stub: it keeps flying and answering."""

import math
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.sitl.helpers import ap_airborne, height, px4_airborne

pytestmark = pytest.mark.lockstep


def _still_answers(c) -> None:
    assert c.cmd(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0


def test_garbage_truncated_bad_crc_unknown_ids_nan():
    for sim, c in (px4_airborne(), ap_airborne()):
        rng = random.Random(5)
        good = mav.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.4).pack(c.enc)
        for i in range(300):
            kind = i % 6
            if kind == 0:
                data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
            elif kind == 1:
                data = good[: rng.randrange(1, len(good))]                 # truncated
            elif kind == 2:
                b = bytearray(good)
                b[-1] ^= 0xFF                                              # bad CRC
                data = bytes(b)
            elif kind == 3:
                b = bytearray(good)
                b[7:10] = (rng.randrange(20000, 60000)).to_bytes(3, "little")   # unknown msg id
                data = bytes(b)
            elif kind == 4:
                data = b"\xfd" * rng.randrange(1, 50) + b"\xfe" * rng.randrange(1, 50)
            else:
                data = bytes(good[j] for j in range(len(good)) if rng.random() > 0.05)
            sim.receive(data)
            c.run(0.005)
        # NaN / inf in every field that matters
        c.sp((math.nan, 0.0, 0.0), 0.5)
        c.sp((0.0, 0.0, 0.0), math.nan)
        c.sp((0.0, math.inf, 0.0), 0.5)
        c.sp((0.0, 0.0, 0.0), 0.5, mask=0, q=(math.nan, 0, 0, 0))
        for cmd in (mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_CMD_DO_SET_MODE, mav.MAV_CMD_NAV_TAKEOFF,
                    mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAV_CMD_REQUEST_MESSAGE):
            c.cmd(cmd, *([math.nan] * 7))
        c.send(mav.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER", math.nan, 9))
        c.send(mav.MAVLink_param_set_message(1, 1, b"\xff\xfe", 1.0, 9))
        c.run(2.0)
        assert sim.armed and not sim.crashed and height(sim) > 1.5
        _still_answers(c)
        assert sim.rx_dropped > 0 and sim.ap.rejected > 0


def test_flood_of_ten_thousand_messages():
    sim, c = px4_airborne()
    blob = bytearray()
    for i in range(10_000):
        if i % 3 == 0:
            m = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
        elif i % 3 == 1:
            m = mav.MAVLink_param_request_read_message(1, 1, b"NO_SUCH_PARAM", -1)
        else:
            m = mav.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.476)
        blob += m.pack(c.enc)
    for i in range(0, len(blob), 4096):     # arbitrary fragmentation
        sim.receive(bytes(blob[i:i + 4096]))
    c.run(1.0)
    assert sim.rx_count >= 10_000
    assert sim.mode_name == "AUTO.LOITER" and height(sim) > 2.0
    _still_answers(c)
