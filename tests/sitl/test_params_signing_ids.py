"""PARAM_SET type rules (PX4 refuses a mismatched type; ArduPilot C-casts), MAVLink 2 signing,
and a foreign system's heartbeat on the link."""

import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.server import SimVehicle
from tests.sitl.helpers import Client

pytestmark = pytest.mark.lockstep
KEY = bytes(range(32))


def _pv(c: Client, dt: float = 0.05) -> list:
    return [m for m in c.run(dt) if m.get_type() == "PARAM_VALUE"]


def test_px4_param_set_with_the_wrong_type_is_refused_without_param_value():
    c = Client(SimVehicle("px4"))
    # COM_OF_LOSS_T is REAL32: an INT32 PARAM_SET (what the old link sent for 1.0) is refused
    c.send(mav.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 3.0, mav.MAV_PARAM_TYPE_INT32))
    got = c.run(0.05)
    assert not [m for m in got if m.get_type() == "PARAM_VALUE"]
    assert [m.text for m in got if m.get_type() == "STATUSTEXT"] == ["param types mismatch param: COM_OF_LOSS_T"]
    assert c.sim.params["COM_OF_LOSS_T"] == 1.0
    # with its own type it is applied and echoed
    c.send(mav.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 3.0, mav.MAV_PARAM_TYPE_REAL32))
    pv = _pv(c)
    assert len(pv) == 1 and pv[0].param_value == 3.0 and pv[0].param_type == mav.MAV_PARAM_TYPE_REAL32
    # an INT32 parameter sent as REAL32 is refused too; bytewise INT32 is applied
    c.send(mav.MAVLink_param_set_message(1, 1, b"COM_RC_IN_MODE", 4.0, mav.MAV_PARAM_TYPE_REAL32))
    assert not _pv(c) and c.sim.params["COM_RC_IN_MODE"] == 1
    c.send(mav.MAVLink_param_set_message(1, 1, b"COM_RC_IN_MODE", struct.unpack("<f", struct.pack("<i", 4))[0],
                                         mav.MAV_PARAM_TYPE_INT32))
    assert _pv(c) and c.sim.params["COM_RC_IN_MODE"] == 4
    # a plain float in an INT32 PARAM_SET is taken bytewise, as PX4's memcpy does
    c.send(mav.MAVLink_param_set_message(1, 1, b"COM_RC_IN_MODE", 1.0, mav.MAV_PARAM_TYPE_INT32))
    assert _pv(c) and c.sim.params["COM_RC_IN_MODE"] == 1065353216


@pytest.mark.parametrize("name, ptype", [("COM_OF_LOSS_T", 9), ("MPC_THR_HOVER", 9), ("MIS_TAKEOFF_ALT", 9),
                                         ("COM_OBL_RC_ACT", 6), ("NAV_DLL_ACT", 6), ("RTL_CONE_ANG", 6),
                                         ("MPC_USE_HTE", 6)])
def test_px4_param_value_reports_the_real_type(name, ptype):
    c = Client(SimVehicle("px4"))
    c.send(mav.MAVLink_param_request_read_message(1, 1, name.encode(), -1))
    assert _pv(c)[0].param_type == ptype


def test_ardupilot_param_set_c_casts_and_ignores_param_type():
    c = Client(SimVehicle("ardupilot", boot_position_delay_s=0.0))
    c.send(mav.MAVLink_param_set_message(1, 1, b"DISARM_DELAY", 4.7, mav.MAV_PARAM_TYPE_REAL32))
    pv = _pv(c)
    assert pv[0].param_value == 4.0 and pv[0].param_type == mav.MAV_PARAM_TYPE_INT8   # its own type
    c.send(mav.MAVLink_param_set_message(1, 1, b"DISARM_DELAY", 300.0, mav.MAV_PARAM_TYPE_INT8))
    assert not _pv(c) and c.sim.params["DISARM_DELAY"] == 4.0                       # out of int8 range
    c.send(mav.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 1.5, mav.MAV_PARAM_TYPE_INT32))
    assert _pv(c)[0].param_value == 1.5                                              # type not checked


def _signed_client(sim: SimVehicle, key: bytes | None) -> Client:
    c = Client(sim)
    for m in (c.enc, c.dec):
        if key is not None:
            m.signing.secret_key = key
            m.signing.timestamp = c_ts[0]
    if key is not None:
        c.enc.signing.sign_outgoing = True
    return c


c_ts = [int((1.7e9 - 1420070400) * 1e5)]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_signing_unsigned_or_wrongly_signed_commands_are_ignored_and_counted(autopilot):
    sim = SimVehicle(autopilot, signing_key=KEY, boot_position_delay_s=0.0)
    good = _signed_client(sim, KEY)
    good.run(1.2)
    hb = [m for m in good.msgs if m.get_type() == "HEARTBEAT"]
    assert hb and good.dec.signing.goodsig_count >= len(hb)                       # output is signed
    assert good.cmd(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
    for key in (None, bytes(32)):                                                 # unsigned, wrong key
        bad = _signed_client(sim, key)
        before = sim.endpoint.rx_unsigned
        assert bad.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) is None               # no ACK
        bad.send(mav.MAVLink_param_set_message(1, 1, b"MPC_THR_HOVER" if autopilot == "px4" else b"MOT_THST_HOVER",
                                               0.3, mav.MAV_PARAM_TYPE_REAL32))
        bad.sp(thrust=0.9)
        assert not [m for m in bad.run(0.1) if m.get_type() == "PARAM_VALUE"]
        assert sim.endpoint.rx_unsigned - before == 3
    assert not sim.armed and 0.3 not in sim.params.values()


def test_unsigned_vehicle_output_is_still_byte_reproducible():
    a, b = SimVehicle("px4", seed=4), SimVehicle("px4", seed=4)
    assert a.advance(2.0) == b.advance(2.0)


@pytest.mark.parametrize("ids, mav_type", [((255, 190), mav.MAV_TYPE_GCS), ((2, 1), mav.MAV_TYPE_QUADROTOR)])
def test_foreign_system_heartbeat_beside_ours(ids, mav_type):
    sim = SimVehicle("px4", foreign_heartbeat=ids)
    c = Client(sim)
    c.run(3.0)
    by_src = {}
    for m in c.msgs:
        by_src.setdefault((m.get_srcSystem(), m.get_srcComponent()), set()).add(m.get_type())
    assert "HEARTBEAT" in by_src[(1, 1)] and "HEARTBEAT" in by_src[ids]
    foreign_hb = [m for m in c.msgs if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == ids[0]]
    assert len(foreign_hb) == 3 and foreign_hb[0].type == mav_type
    if ids[1] == 1:       # a second autopilot also sends decoy telemetry far from ours
        lp = [m for m in c.msgs if m.get_type() == "LOCAL_POSITION_NED" and m.get_srcSystem() == 2]
        assert lp and lp[0].x == 100.0
    # commands to sysid 1 are still ours
    assert c.cmd(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
