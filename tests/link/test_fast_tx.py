"""offboard/link/fast_tx.py against pymavlink: the same bytes as `<name>_encode(...).pack(mav)`
for random values (NaN, inf, zeros that the trailing-zero cut removes, any sequence number and
ids), the same refusal (an exception) for a value out of a field's range, and pymavlink's own
signed frames when the MAVLink object signs."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link import fast_tx

pytestmark = pytest.mark.unit

F = st.one_of(st.floats(width=32), st.sampled_from([0.0, -0.0, 1.0]), st.floats())  # doubles: rounded
INT = st.one_of(st.integers(0, 255), st.integers(-2, 2**33), st.sampled_from([0, 0, 0]))
U8 = st.one_of(st.integers(0, 255), st.sampled_from([0, 256, -1]))


def _mav(seq: int, sysid: int, compid: int) -> mavlink.MAVLink:
    m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    m.seq = seq
    return m


def _outcome(fn, *args):
    try:
        return fn(*args)
    except Exception as exc:  # noqa: BLE001 - the refusal itself is compared
        return type(exc)


def assert_same(encode_name: str, fast, mav_args: tuple, args: tuple, sign: bool = False) -> None:
    a, b = _mav(*mav_args), _mav(*mav_args)
    if sign:
        for m in (a, b):
            m.signing.secret_key, m.signing.sign_outgoing, m.signing.timestamp = bytes(32), True, 1000
    ref = _outcome(lambda: getattr(a, encode_name)(*args).pack(a))
    got = _outcome(fast, b, *args)
    assert ref == got
    assert a.signing.timestamp == b.signing.timestamp


MAV = st.tuples(st.integers(0, 255), st.integers(0, 255), st.integers(0, 255))


@settings(max_examples=300, deadline=None)
@given(MAV, st.tuples(INT, U8, U8, U8, st.lists(F, min_size=4, max_size=4), F, F, F, F), st.booleans())
def test_set_attitude_target_bytes(mav_args, args, sign):
    assert_same("set_attitude_target_encode", fast_tx.set_attitude_target, mav_args, args, sign)


@settings(max_examples=300, deadline=None)
@given(MAV, st.tuples(INT, U8, U8, U8, st.integers(0, 65535), *([F] * 11)), st.booleans())
def test_set_position_target_bytes(mav_args, args, sign):
    assert_same("set_position_target_local_ned_encode", fast_tx.set_position_target_local_ned, mav_args, args,
                sign)


def test_the_links_setpoint_and_a_zero_payload():
    """What send_setpoint sends, and a payload that is all zeros (one byte is kept)."""
    for args in [(1234, 1, 1, 128, (1.0, 0.0, 0.0, 0.0), 0.1, -0.2, 0.3, 0.5),
                 (0, 0, 0, 0, (0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0)]:
        assert_same("set_attitude_target_encode", fast_tx.set_attitude_target, (255, 1, 191), args)
