"""Parameters: the reported type, PX4's bytewise integers, read-back, and a loud failure when a
safety parameter was not applied."""

from __future__ import annotations

import struct

import pytest

from offboard.link.params import decode_value, encode_value
from offboard.link.results import Result
from tests.link.helpers import make, run, until


def _refuse_mismatched_types(tap):
    """Like PX4 ("param types mismatch"): a PARAM_SET whose type is not the parameter's own is
    ignored, no echo. Built here from the SITL's own parameter table."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    tap.refused = []

    def up(data: bytes) -> bytes:
        keep = []
        for m in parser.parse_buffer(data) or []:
            if m.get_msgId() < 0:
                continue
            if m.get_type() == "PARAM_SET":
                name = m.param_id.rstrip("\x00") if isinstance(m.param_id, str) else m.param_id.decode().rstrip("\x00")
                p = tap.sim.ap.params.get(name)
                if p is not None and p.ptype != m.param_type:
                    tap.refused.append(name)
                    continue
            keep.append(bytes(m.get_msgbuf()))
        return b"".join(keep)
    tap.uplink = up


@pytest.mark.unit
def test_bytewise_and_c_cast_encodings():
    raw = encode_value(1, 6, bytewise=True)                      # PX4 INT32 1
    assert struct.pack("<f", raw) == b"\x01\x00\x00\x00"
    assert decode_value(raw, 6, bytewise=True) == 1.0
    assert decode_value(encode_value(-3, 2, True), 2, True) == -3.0  # INT8, sign kept
    assert decode_value(encode_value(10040, 6, True), 6, True) == 10040.0
    assert encode_value(8, 6, bytewise=False) == 8.0              # ArduPilot casts
    assert encode_value(0.5, 9, bytewise=True) == 0.5             # REAL32 is a float everywhere


@pytest.mark.lockstep
def test_px4_float_parameter_set_and_restored_as_real32_on_a_type_checking_vehicle():
    """COM_OF_LOSS_T is REAL32: restoring 1.0 must not go out as INT32 (real PX4 refused that)."""
    tap, tr, link = make("px4")
    _refuse_mismatched_types(tap)
    run(tap, tr, link, 1.1)
    p = link.prepare_offboard(tap.t_s)
    assert until(tap, tr, link, lambda: p.done, 3.0)
    assert p.ok, p.describe()
    assert tap.sim.params["COM_OF_LOSS_T"] == pytest.approx(0.5)
    assert link.restore_params(tap.t_s) == ["COM_OF_LOSS_T"]
    run(tap, tr, link, 0.3)
    assert tap.sim.params["COM_OF_LOSS_T"] == pytest.approx(1.0) and tap.refused == []
    assert {m.param_type for m in tap.sent("PARAM_SET")} == {9}


@pytest.mark.lockstep
def test_px4_integer_parameter_goes_bytewise_with_its_type():
    tap, tr, link = make("px4")
    _refuse_mismatched_types(tap)
    run(tap, tr, link, 1.1)
    link.request_param("COM_RC_IN_MODE", tap.t_s)
    run(tap, tr, link, 0.1)
    assert link.params["COM_RC_IN_MODE"] == 1.0 and link.store.types["COM_RC_IN_MODE"] == 6
    p = link.set_param("COM_RC_IN_MODE", 4, tap.t_s)
    assert until(tap, tr, link, lambda: p.done, 1.0)
    assert p.ok, p.describe()
    assert tap.sim.params["COM_RC_IN_MODE"] == 4
    m = tap.sent("PARAM_SET")[-1]
    assert m.param_type == 6 and struct.pack("<f", m.param_value) == struct.pack("<i", 4)


@pytest.mark.lockstep
def test_a_set_the_vehicle_ignores_fails_prepare_naming_the_parameter():
    tap, tr, link = make("px4")
    run(tap, tr, link, 1.1)
    tap.uplink = lambda b: b"" if b"COM_OF_LOSS_T" in b and b[7:10] == b"\x17\x00\x00" else b  # drop PARAM_SET (id 23)
    p = link.prepare_offboard(tap.t_s)
    assert until(tap, tr, link, lambda: p.done, 6.0)
    assert p.result is Result.FAILED and "COM_OF_LOSS_T" in p.message, p.describe()
    assert tap.sim.params["COM_OF_LOSS_T"] == pytest.approx(1.0)


@pytest.mark.lockstep
def test_an_echo_that_differs_fails_prepare_naming_the_parameter():
    """ArduPilot keeps GUID_TIMEOUT (a vehicle that clamps it): the read-back says so."""
    tap, tr, link = make("ardupilot")
    run(tap, tr, link, 1.2)

    # the vehicle ignores the PARAM_SET (one packet per write: msgid 23 in bytes 7..9) ...
    tap.uplink = lambda b: b"" if b"GUID_TIMEOUT" in b and b[7:10] == b"\x17\x00\x00" else b
    p = link.prepare_offboard(tap.t_s)
    for _ in range(800):  # 8 s of vehicle time
        tr.feed(tap.advance(0.01))
        if tap.sent("PARAM_SET"):
            link.request_param("GUID_TIMEOUT", tap.t_s)  # ... and reports its unchanged value
        link.poll(tap.t_s)
        link.service(tap.t_s)
        if p.done:
            break
    assert p.result is Result.FAILED and "GUID_TIMEOUT" in p.message, p.describe()
    assert tap.sim.params["GUID_TIMEOUT"] == pytest.approx(3.0)


@pytest.mark.lockstep
def test_a_parameter_that_is_not_given_back_is_said():
    tap, tr, link = make("px4")
    run(tap, tr, link, 1.1)
    p = link.prepare_offboard(tap.t_s)
    assert until(tap, tr, link, lambda: p.done, 3.0) and p.ok
    tap.uplink = lambda b: b""                  # the vehicle went away
    assert link.restore_params(tap.t_s) == ["COM_OF_LOSS_T"]
    run(tap, tr, link, 2.0)
    assert any("not restored" in w and "COM_OF_LOSS_T" in w for w in link.warnings)


@pytest.mark.lockstep
def test_a_non_finite_param_value_is_not_stored_and_prepare_offboard_does_not_raise():
    """A hostile PARAM_VALUE GUID_OPTIONS = NaN (found by test_fuzz's flight: prepare_offboard
    raised "cannot convert float NaN to integer" inside the mission's tick) is dropped: the
    value the vehicle reported before stays, and prepare_offboard sets bit 3 as usual."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    tap, tr, link = make("ardupilot", params={"GUID_OPTIONS": 0}, boot_position_delay_s=0.0)
    run(tap, tr, link, 1.2)
    assert link.store.values.get("GUID_OPTIONS") == 0.0                 # read at identification
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    nan = enc.param_value_encode(b"GUID_OPTIONS", float("nan"), mavlink.MAV_PARAM_TYPE_INT32, 100, 5)
    run(tap, tr, link, 0.05, extra=bytes(nan.pack(enc)))
    assert link.store.values["GUID_OPTIONS"] == 0.0 and link.store.rejected == 1
    p = link.prepare_offboard(tap.t_s)
    assert until(tap, tr, link, lambda: p.done, 3.0)
    assert p.ok, p.describe()
    assert int(tap.sim.params["GUID_OPTIONS"]) & 8
