"""offboard/link/fast_rx.py's FastMAVLink against pymavlink's own MAVLink parser: the same
messages (class, __dict__ keys in order, values and their types, header, frame bytes, CRC), the
same BAD_DATA (and reasons), the same counters and buffer state after every chunk, on random
valid frames of every message the dialect has (so every one the SITLs send), on garbage,
truncated, bit-flipped, MAVLink 1, signed, bad-flag and unknown-id frames, concatenated and cut
at random points; and the same link stats and observations when a PymavlinkLink parses with it."""

from __future__ import annotations

import math
import random
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link.fast_rx import FastMAVLink, decoder_for
from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport

pytestmark = pytest.mark.unit

IDS = sorted(mavlink.mavlink_map)
UNKNOWN_ID = 0x7F1234  # no message of the dialect
assert UNKNOWN_ID not in mavlink.mavlink_map
KEY = bytes(range(32))


def _same(a, b) -> bool:
    """Equal values of the same type (NaN equals NaN: both came from the same bits)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, mavlink.MAVLink_header):
        return list(vars(a).items()) == list(vars(b).items())
    return a == b


def assert_same_msg(a, b) -> None:
    assert type(a) is type(b)
    assert list(vars(a)) == list(vars(b))  # same attributes, set in the same order
    for k in vars(a):
        assert _same(vars(a)[k], vars(b)[k]), (a.get_type(), k, vars(a)[k], vars(b)[k])


def _state(mav) -> tuple:
    return (bytes(mav.buf[mav.buf_index:]), mav.buf_index == 0, mav.expected_length, mav.total_packets_received,
            mav.total_bytes_received, mav.total_receive_errors, mav.have_prefix_error,
            mav.signing.sig_count, mav.signing.reject_count)


def _pair(key: bytes | None = None):
    a, b = mavlink.MAVLink(None, 1, 191), FastMAVLink(None, 1, 191)
    for m in (a, b):
        m.robust_parsing = True
        if key is not None:
            m.signing.secret_key = key
            m.signing.allow_unsigned_callback = lambda _mav, _mid: False
    return a, b


def assert_parse_same(chunks: list[bytes], key: bytes | None = None) -> int:
    """Feed both parsers the same chunks; everything must agree after each. Returns #messages."""
    ref, fast = _pair(key)
    n = 0
    for c in chunks:
        a, b = ref.parse_buffer(c), fast.parse_buffer(c)
        assert (a is None) == (b is None)
        assert len(a or []) == len(b or [])
        for x, y in zip(a or [], b or []):
            assert_same_msg(x, y)
        assert _state(ref) == _state(fast)
        n += len(a or [])
    return n


def frame(msg_id: int, payload: bytes, *, seq: int = 7, sysid: int = 1, compid: int = 1, incompat: int = 0,
          compat: int = 0, crc_extra: int | None = None) -> bytes:
    """A MAVLink 2 frame with a right CRC (for crc_extra; the message's own by default)."""
    if crc_extra is None:
        crc_extra = mavlink.mavlink_map[msg_id].crc_extra
    head = bytes([0xFD, len(payload), incompat, compat, seq, sysid, compid, msg_id & 0xFF, (msg_id >> 8) & 0xFF,
                  msg_id >> 16])
    crc = mavlink.x25crc(head[1:] + payload + bytes([crc_extra])).crc
    return head + payload + struct.pack("<H", crc)


def test_every_message_type_decodes_the_same():
    """All-zero, all-0xFF, random, short (trailing zeros cut) and long payloads of every id."""
    rnd = random.Random(5)
    for mid in IDS:
        size = mavlink.mavlink_map[mid].unpacker.size
        payloads = [bytes(size), b"\xff" * size, bytes(rnd.randrange(256) for _ in range(size)),
                    bytes(rnd.randrange(256) for _ in range(rnd.randrange(0, size + 1))),
                    bytes(rnd.randrange(256) for _ in range(min(255, size + rnd.randrange(1, 20)))), b"\x01"]
        assert decoder_for(mid) is not None
        assert assert_parse_same([b"".join(frame(mid, p, seq=k) for k, p in enumerate(payloads))]) == len(payloads)


@st.composite
def _valid(draw) -> bytes:
    mid = draw(st.sampled_from(IDS))
    size = mavlink.mavlink_map[mid].unpacker.size
    payload = draw(st.binary(min_size=0, max_size=min(255, size + 4)))
    return frame(mid, payload, seq=draw(st.integers(0, 255)), sysid=draw(st.integers(0, 255)),
                 compid=draw(st.integers(0, 255)), compat=draw(st.sampled_from([0, 0, 0, 1, 0x80])))


@st.composite
def _piece(draw) -> bytes:
    """A valid frame, or one of the things a link must refuse or hand to pymavlink."""
    kind = draw(st.sampled_from(["valid"] * 6 + ["garbage", "truncated", "flip", "v1", "signed", "flags",
                                                  "unknown", "markers"]))
    f = draw(_valid())
    if kind == "valid":
        return f
    if kind == "garbage":
        return draw(st.binary(min_size=1, max_size=40))
    if kind == "truncated":
        return f[:draw(st.integers(0, len(f) - 1))]
    if kind == "flip":
        i = draw(st.integers(0, len(f) - 1))
        return f[:i] + bytes([f[i] ^ (1 << draw(st.integers(0, 7)))]) + f[i + 1:]
    if kind == "v1":
        enc = mavlink.MAVLink(None, 1, 1)
        return bytes(enc.heartbeat_encode(2, 12, 1, 0, 4).pack(enc, force_mavlink1=True))
    if kind == "signed":
        enc = mavlink.MAVLink(None, 1, 1)
        enc.signing.secret_key = draw(st.sampled_from([KEY, bytes(32)]))
        enc.signing.sign_outgoing = True
        enc.signing.timestamp = draw(st.integers(0, 2**40))
        return bytes(enc.attitude_quaternion_encode(1, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3).pack(enc))
    if kind == "flags":
        return frame(0, bytes(9), incompat=draw(st.integers(2, 255)))
    if kind == "unknown":
        return frame(UNKNOWN_ID, draw(st.binary(max_size=30)), crc_extra=draw(st.integers(0, 255)))
    return draw(st.sampled_from([b"\xfd", b"\xfe", b"\xfd\x05", b"\xfe\x00", b"\xfd\x00\x00"]))


def _cut(draw, data: bytes) -> list[bytes]:
    cuts = sorted(draw(st.lists(st.integers(0, len(data)), max_size=6)))
    return [data[a:b] for a, b in zip([0] + cuts, cuts + [len(data)])]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_random_streams_parse_the_same(data):
    stream = b"".join(data.draw(st.lists(_piece(), min_size=1, max_size=12)))
    assert_parse_same(_cut(data.draw, stream))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_with_a_signing_key_it_is_pymavlink(data):
    stream = b"".join(data.draw(st.lists(_piece(), min_size=1, max_size=8)))
    assert_parse_same(_cut(data.draw, stream), key=KEY)


def _vehicle_stream(draw) -> bytes:
    """What an autopilot streams (heartbeat first, then what the link reads), with noise."""
    enc = mavlink.MAVLink(None, 1, 1)
    out = []

    def put(m):
        out.append(bytes(m.pack(enc)))
        enc.seq = (enc.seq + 1) % 256

    put(enc.heartbeat_encode(2, 12, 129, 0, 4))
    f = st.floats(width=32, allow_nan=True, allow_infinity=True)
    for _ in range(draw(st.integers(1, 10))):
        t = draw(st.integers(0, 2**32 - 1))
        which = draw(st.sampled_from(["quat", "pos", "imu", "att", "ext", "rc", "text", "param", "ack", "noise",
                                      "foreign"]))
        if which == "quat":
            put(enc.attitude_quaternion_encode(t, 1.0, 0.0, 0.0, 0.0, draw(f), draw(f), draw(f)))
        elif which == "pos":
            put(enc.local_position_ned_encode(t, draw(f), draw(f), draw(f), draw(f), draw(f), draw(f)))
        elif which == "imu":
            put(enc.highres_imu_encode(t * 1000, draw(f), draw(f), draw(f), 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
        elif which == "att":
            put(enc.attitude_encode(t, draw(f), draw(f), draw(f), 0.0, 0.0, 0.0))
        elif which == "ext":
            put(enc.extended_sys_state_encode(0, draw(st.integers(0, 4))))
        elif which == "rc":
            put(enc.rc_channels_encode(t, draw(st.integers(0, 18)), *([1500] * 18), draw(st.integers(0, 255))))
        elif which == "text":
            put(enc.statustext_encode(4, draw(st.binary(max_size=50))))
        elif which == "param":
            put(enc.param_value_encode(draw(st.binary(max_size=16)), draw(f), 9, 100, 3))
        elif which == "ack":
            put(enc.command_ack_encode(draw(st.integers(0, 65535)), draw(st.integers(0, 9))))
        elif which == "foreign":
            other = mavlink.MAVLink(None, 7, 1)
            out.append(bytes(other.heartbeat_encode(2, 3, 0, 0, 4).pack(other)))
        else:
            out.append(draw(_piece()))
    return b"".join(out)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data(), st.booleans())
def test_link_stats_and_observations_the_same(data, signed):
    """A PymavlinkLink parsing with FastMAVLink and one parsing with pymavlink's MAVLink."""
    chunks = _cut(data.draw, _vehicle_stream(data.draw))
    links = []
    for fast in (False, True):
        link = PymavlinkLink(MemoryTransport(lambda _b: None), autopilot="px4", signing_key=KEY if signed else None)
        if not fast:  # the same MAVLink state, parsed by pymavlink's own parse_buffer
            link.mav.parse_buffer = mavlink.MAVLink.parse_buffer.__get__(link.mav)
        links.append(link)
    for k, c in enumerate(chunks):
        obs = []
        for link in links:
            link.transport.feed(c)
            obs.append(link.poll(0.01 * k))
        assert repr(obs[0]) == repr(obs[1])
    a, b = links
    assert a.stats == b.stats and a.statustext == b.statustext and a.rc_present == b.rc_present
    assert a.params == b.params and a.ident.warnings == b.ident.warnings and a._rate_window == b._rate_window
    assert _state(a.mav) == _state(b.mav)
