"""sitl.wire frames the SITL's output byte for byte as pymavlink's pack() does.

A property test per message class the SITL sends (random field values, seq and source ids,
extension fields given or left to their defaults), both entry points (constructor arguments,
and a built object's attributes), and whole lockstep flights of both flavours with every
stream on, compared against the same flight encoded by pymavlink.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl import wire
from sitl.endpoint import MSG_ID
from sitl.server import SimVehicle

pytestmark = pytest.mark.unit

# every class the SITL encodes: telemetry, ground truth, the outbox (acks, text, parameters), foreign
SENT = [mav.MAVLink_heartbeat_message, mav.MAVLink_attitude_message, mav.MAVLink_attitude_quaternion_message,
        mav.MAVLink_highres_imu_message, mav.MAVLink_local_position_ned_message, mav.MAVLink_odometry_message,
        mav.MAVLink_sys_status_message, mav.MAVLink_extended_sys_state_message,
        mav.MAVLink_global_position_int_message, mav.MAVLink_home_position_message,
        mav.MAVLink_attitude_target_message, mav.MAVLink_autopilot_version_message,
        mav.MAVLink_hil_state_quaternion_message, mav.MAVLink_sim_state_message,
        mav.MAVLink_gps_global_origin_message, mav.MAVLink_raw_imu_message, mav.MAVLink_scaled_imu_message,
        mav.MAVLink_gps_raw_int_message, mav.MAVLink_ekf_status_report_message, mav.MAVLink_rc_channels_message,
        mav.MAVLink_command_ack_message, mav.MAVLink_statustext_message, mav.MAVLink_param_value_message]

_INT_BITS = {"uint8_t": (0, 8), "int8_t": (1, 8), "uint16_t": (0, 16), "int16_t": (1, 16),
             "uint32_t": (0, 32), "int32_t": (1, 32), "uint64_t": (0, 64), "int64_t": (1, 64)}


def _scalar(ftype: str) -> st.SearchStrategy:
    if ftype in ("float", "double"):
        width = 32 if ftype == "float" else 64
        # zeros often (the truncation), specials, and any value the wire type holds
        return st.one_of(st.just(0.0), st.just(-0.0), st.sampled_from([math.nan, math.inf, -math.inf]),
                         st.floats(width=width, allow_nan=True, allow_infinity=True))
    signed, bits = _INT_BITS[ftype]
    lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    return st.one_of(st.just(0), st.integers(lo, hi))


def _field(cls: type, name: str) -> st.SearchStrategy:
    ftype = dict(zip(cls.fieldnames, cls.fieldtypes))[name]
    n = dict(zip(cls.ordered_fieldnames, cls.array_lengths))[name]
    if ftype.startswith("char"):
        return st.binary(max_size=n)        # pymavlink pads char arrays with zeros (struct "Ns")
    base = ftype.split("[")[0]
    if n:
        return st.lists(_scalar(base), min_size=n, max_size=n)
    return _scalar(base)


@st.composite
def _args(draw, cls: type) -> list:
    """Constructor arguments: every field, or only up to some extension field (defaults after)."""
    args = [draw(_field(cls, n)) for n in cls.fieldnames]
    n_default = len(cls.__init__.__defaults__ or ())
    keep = draw(st.integers(len(args) - n_default, len(args)))
    return args[:keep]


def _pymavlink(cls: type, args: list, seq: int, sysid: int, compid: int) -> bytes:
    enc = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    enc.seq = seq
    return cls(*args).pack(enc)


@pytest.mark.parametrize("cls", SENT, ids=lambda c: c.msgname)
@settings(max_examples=30, deadline=None)
@given(data=st.data(), seq=st.integers(0, 255), sysid=st.integers(0, 255), compid=st.integers(0, 255))
def test_frame_equals_pymavlink_pack(cls, data, seq, sysid, compid):
    args = data.draw(_args(cls))
    s = wire.spec(cls)
    want = _pymavlink(cls, args, seq, sysid, compid)
    assert wire.frame(s, s.payload(*args), seq, sysid, compid) == want
    built = cls(*args)
    assert wire.frame(s, s.payload(*wire.object_args(built, s)), seq, sysid, compid) == want


@pytest.mark.parametrize("cls", SENT, ids=lambda c: c.msgname)
def test_all_zero_payload_keeps_one_byte(cls):
    args = [b"" if t.startswith("char") else ([0] * n if n else 0)
            for t, n in zip(cls.fieldtypes, [dict(zip(cls.ordered_fieldnames, cls.array_lengths))[f]
                                                for f in cls.fieldnames])]
    s = wire.spec(cls)
    assert wire.frame(s, s.payload(*args), 7, 1, 1) == _pymavlink(cls, args, 7, 1, 1)


def test_every_telemetry_builder_is_covered():
    sim = SimVehicle("px4", seed=0)
    assert {s.cls for _, s in sim.telemetry.fields.values()} <= set(SENT)
    assert {mav.mavlink_map[i] for i in MSG_ID.values()} <= set(SENT)     # every stream and request


def _flight_bytes(autopilot: str, fast: bool) -> bytes:
    """A lockstep boot, arm and setpoint stream with every stream of the flavour on (ArduPilot
    starts with only the heartbeat), RC present; pymavlink encodes when fast is False."""
    from tests.sitl.helpers import Client
    sim = SimVehicle(autopilot, seed=3, boot_position_delay_s=0.5)
    sim.endpoint._fast = fast
    c = Client(sim)
    out = bytearray()
    for name in sorted(sim.ap.STREAMS):
        c.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                                MSG_ID[name], 20_000, 0, 0, 0, 0, 0))
        c.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                                MSG_ID[name], 0, 0, 0, 0, 0, 0))
    c.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                                            MSG_ID["AUTOPILOT_VERSION"], 0, 0, 0, 0, 0, 0))
    c.send(mav.MAVLink_param_request_list_message(1, 1))
    c.send(mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    sim.pilot_set_mode("POSCTL" if autopilot == "px4" else "LOITER")
    for _ in range(100):
        c.sp(thrust=0.6)
        out += sim.advance(0.02)
    return bytes(out)


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_flight_encodes_the_same_bytes_as_pymavlink(autopilot):
    fast, slow = _flight_bytes(autopilot, True), _flight_bytes(autopilot, False)
    assert len(fast) > 50_000 and fast == slow
