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
        mav.MAVLink_estimator_status_message,
        mav.MAVLink_gps_raw_int_message, mav.MAVLink_ekf_status_report_message, mav.MAVLink_rc_channels_message,
        mav.MAVLink_vfr_hud_message, mav.MAVLink_ahrs2_message, mav.MAVLink_scaled_pressure_message,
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
    assert wire.frame(s, s.payload(*s.getter(built)), seq, sysid, compid) == want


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


def _flight_bytes(autopilot: str, fast: bool) -> tuple[tuple[bytes, int, int], int, int]:
    """A lockstep boot, arm and setpoint stream with every stream of the flavour on (ArduPilot
    starts with only the heartbeat), RC present, setpoints whole, fragmented, after garbage: the
    output bytes and the endpoint's counts, then how many frames sitl.wire encoded and how many
    messages it decoded. pymavlink encodes and decodes when fast is False."""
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
    for k in range(100):
        sp = mav.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                                     0.6).pack(c.enc)
        if k % 10 == 3:           # fragmented: half now, half with the next frame
            sim.receive(sp[:7])
            sp = sp[7:] + mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(c.enc)
        elif k % 10 == 5:         # garbage and a bad CRC before a good frame
            sim.receive(b"\x00garbage\xfd\x01" + sp[:-1] + b"\x00")
        elif k % 10 == 7:         # a foreign target and an unknown id
            sp += mav.MAVLink_set_attitude_target_message(0, 9, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.9).pack(c.enc)
            sp += bytes((0xFD, 1, 0, 0, 0, 255, 190, 0x39, 0x30, 0x00, 1, 0, 0))
        sim.receive(sp)
        out += sim.advance(0.02)
    ep = sim.endpoint
    return (bytes(out), ep.rx_count, ep.rx_dropped), ep.wire_tx, ep.wire_rx


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_flight_encodes_the_same_bytes_as_pymavlink(autopilot):
    (fast, fast_tx, fast_rx), (slow, slow_tx, slow_rx) = _flight_bytes(autopilot, True), _flight_bytes(autopilot, False)
    assert len(fast[0]) > 50_000 and fast[2] > 0 and fast == slow
    # the fast path did the work: every frame out, and the whole setpoints in (pymavlink none)
    assert fast_tx == len(_pymavlink_parse(fast[0])) and fast_rx >= 50 and (slow_tx, slow_rx) == (0, 0)


# --- input: sitl.wire.parse against pymavlink's parse_buffer -------------------------------------
RECEIVED = [mav.MAVLink_set_attitude_target_message, mav.MAVLink_set_position_target_local_ned_message,
            mav.MAVLink_command_long_message, mav.MAVLink_command_int_message, mav.MAVLink_set_mode_message,
            mav.MAVLink_param_request_list_message, mav.MAVLink_param_request_read_message,
            mav.MAVLink_param_set_message, mav.MAVLink_heartbeat_message, mav.MAVLink_timesync_message,
            mav.MAVLink_request_data_stream_message, mav.MAVLink_radio_status_message]


def _pymavlink_parse(data: bytes) -> list:
    rx = mav.MAVLink(None, srcSystem=0, srcComponent=0)
    rx.robust_parsing = True
    return rx.parse_buffer(data) or []


def _same(a, b) -> bool:
    """Equal as a handler sees them and as pymavlink stores them (NaN-safe: by repr)."""
    def state(m):
        raw = [getattr(m, f"_{n}_raw", None) for n in m.fieldnames]
        return (type(m), vars(m.get_header()), bytes(m._msgbuf), bytes(m._payload), m._crc, m._signed,
                m._link_id, repr([getattr(m, n) for n in m.fieldnames]), raw)
    return state(a) == state(b)


@st.composite
def _frames(draw, classes=RECEIVED) -> bytes:
    out = b""
    for _ in range(draw(st.integers(1, 3))):
        cls = draw(st.sampled_from(classes))
        out += _pymavlink(cls, draw(_args(cls)), draw(st.integers(0, 255)), draw(st.integers(0, 255)),
                          draw(st.integers(0, 255)))
    return out


@settings(max_examples=80, deadline=None)
@given(data=_frames())
def test_parse_of_whole_frames_equals_pymavlink(data):
    got, want = wire.parse(data), _pymavlink_parse(data)
    assert got is not None and len(got) == len(want) and all(_same(a, b) for a, b in zip(got, want))


@settings(max_examples=40, deadline=None)
@given(data=_frames(RECEIVED + SENT), cut=st.integers(0, 300), pos=st.integers(0, 300), byte=st.integers(0, 255))
def test_parse_of_damaged_input_is_pymavlink_or_declined(data, cut, pos, byte):
    """A cut, a changed byte: wire.parse declines (the endpoint hands it to pymavlink) or agrees."""
    b = bytearray(data[:max(1, len(data) - cut % 40)] if cut % 3 == 0 else data)
    b[pos % len(b)] = byte
    got = wire.parse(bytes(b))
    if got is not None:
        want = _pymavlink_parse(bytes(b))
        assert len(got) == len(want) and all(_same(x, y) for x, y in zip(got, want))


def test_parse_declines_signed_v1_and_garbage():
    enc = mav.MAVLink(None, 1, 1)
    hb = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    assert wire.parse(hb.pack(enc, force_mavlink1=True)) is None
    assert wire.parse(b"\x00" + hb.pack(enc)) is None and wire.parse(hb.pack(enc)[:-1]) is None
    enc.signing.secret_key, enc.signing.sign_outgoing = b"k" * 32, True
    assert wire.parse(hb.pack(enc)) is None
    assert wire.parse(b"") == []


def _value(rng, ftype: str, n: int):
    base = ftype.split("[")[0]
    if base == "char":
        return bytes(rng.randrange(32, 127) for _ in range(rng.randrange(n + 1)))
    if base in ("float", "double"):
        one = lambda: rng.choice([0.0, rng.uniform(-1e3, 1e3), math.nan])     # noqa: E731
    else:
        signed, bits = _INT_BITS[base]
        lo = -(1 << (bits - 1)) if signed else 0
        one = lambda: rng.choice([0, rng.randrange(lo, lo + (1 << bits))])   # noqa: E731
    return [one() for _ in range(n)] if n else one()


def test_every_class_of_the_dialect_frames_and_parses_as_pymavlink():
    """Cheap breadth beyond the classes the SITL uses today (parse takes any known id)."""
    import random
    rng = random.Random(13)
    for cls in mav.mavlink_map.values():
        lens = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
        for _ in range(3):
            args = [_value(rng, t, lens[n]) for n, t in zip(cls.fieldnames, cls.fieldtypes)]
            s = wire.spec(cls)
            want = _pymavlink(cls, args, 200, 1, 1)
            assert wire.frame(s, s.payload(*args), 200, 1, 1) == want, cls.msgname
            assert wire.frame(s, s.payload(*s.getter(cls(*args))), 200, 1, 1) == want
            got, ref = wire.parse(want), _pymavlink_parse(want)
            assert got is not None and len(got) == 1 and _same(got[0], ref[0]), cls.msgname
