"""Contract 8 (only the identified autopilot is obeyed) and contract 7 (MAVLink 2 signing)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.errors import ConfigError
from offboard.link.results import Result
from offboard.link.signing import load_key, parse_key, setup_signing
from tests.link.helpers import make, run, until

KEY = bytes(range(32))


def _other(sysid: int, compid: int = 1, key: bytes | None = None):
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        setup_signing(mav, key)  # Unix-time based, as an autopilot's
    return mav


def _hb(mav, autopilot=12, mav_type=2) -> bytes:
    return mav.heartbeat_encode(mav_type, autopilot, 1, (4 << 16) | (3 << 24), 4).pack(mav)


@pytest.mark.lockstep
def test_another_systems_heartbeat_and_ack_are_ignored_and_said_once():
    tap, tr, link = make("px4")
    run(tap, tr, link, 1.1)
    assert link.info.system_id == 1
    tap.uplink = lambda b: b""                       # the vehicle will not answer ...
    pend = link.arm(True, tap.t_s)
    other = _other(7)
    ack = other.command_ack_encode(400, 0).pack(other)  # ... but system 7 "accepts" our arm
    run(tap, tr, link, 0.05, extra=_hb(other) + ack + _hb(other))
    assert not pend.done and not link.armed
    assert link.info.system_id == 1 and link.stats.foreign >= 3
    assert len(link.warnings) == 1 and "system 7" in link.warnings[0]
    run(tap, tr, link, 2.0)
    assert pend.result is Result.TIMEOUT


@pytest.mark.lockstep
def test_a_gcs_first_is_not_the_vehicle_and_expected_sysid_refuses_others():
    tap, tr, link = make("px4", link_kw={"expected_sysid": 2})
    gcs = _other(255, 190)
    run(tap, tr, link, 1.1, extra=_hb(gcs, autopilot=8, mav_type=6))
    assert link.info is None and link.stats.foreign > 0
    assert any("system 1" in w and "expected system 2" in w for w in link.warnings)
    tap2, tr2, link2 = make("px4", system_id=2, link_kw={"expected_sysid": 2})
    run(tap2, tr2, link2, 1.1)
    assert link2.info is not None and link2.info.system_id == 2


@pytest.mark.unit
def test_key_files(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    hexf = tmp_path / "hex.key"
    hexf.write_text(KEY.hex() + "\n")
    assert load_key(raw) == KEY and load_key(hexf) == KEY
    bad = tmp_path / "short.key"
    bad.write_bytes(b"abc")
    with pytest.raises(ConfigError, match="short.key"):
        load_key(bad)
    with pytest.raises(ConfigError, match="missing.key"):
        load_key(tmp_path / "missing.key")
    with pytest.raises(ConfigError):
        parse_key(b"z" * 64)


def _resign(key: bytes):
    """Downlink filter: the vehicle's packets re-sent signed with `key` (an autopilot with
    signing enabled)."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    enc = _other(1, 1, key)

    def f(data: bytes) -> bytes:
        out = []
        for m in parser.parse_buffer(data) or []:
            if m.get_msgId() >= 0:
                out.append(bytes(m.pack(enc)))
                enc.seq = (enc.seq + 1) % 256
        return b"".join(out)
    return f


@pytest.mark.lockstep
def test_signed_traffic_is_accepted_and_what_we_send_is_signed():
    tap, tr, link = make("px4", link_kw={"signing_key": KEY})
    tap.downlink = _resign(KEY)
    run(tap, tr, link, 1.1)
    assert link.info is not None and link.hover_thrust_norm == pytest.approx(0.5)
    assert link.stats.unsigned == 0
    check = mavlink.MAVLink(None)
    check.robust_parsing = True
    setup_signing(check, KEY, initial_timestamp=0)
    sent = [m for m in check.parse_buffer(b"".join(bytes(m.get_msgbuf()) for m in tap.received)) or []]
    assert sent and all(m.get_msgId() >= 0 for m in sent)     # every packet verifies with the key


@pytest.mark.lockstep
@pytest.mark.parametrize("downlink", ["unsigned", "wrong-key"])
def test_unsigned_or_wrongly_signed_traffic_is_refused_and_counted(downlink):
    tap, tr, link = make("px4", link_kw={"signing_key": KEY})
    if downlink == "wrong-key":
        tap.downlink = _resign(bytes(32))
    run(tap, tr, link, 1.1)
    assert link.info is None and link.stats.unsigned > 5
    assert link.stats.samples == 0 and len(link.warnings) == 1 and "signing key" in link.warnings[0]
