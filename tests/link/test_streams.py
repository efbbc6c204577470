"""The streams the link stops (nothing in the product reads them) and gives back at close, against
the SITL's own endpoint; counts are per second of vehicle (lockstep) time."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.link.helpers import drop_messages, make, run

pytestmark = pytest.mark.lockstep

STOPPED = {"ATTITUDE", "GLOBAL_POSITION_INT", "ODOMETRY"}
# what other parts of the product (or a GCS reading our log) read: must keep flowing
KEPT = {"ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "HIGHRES_IMU", "HIL_STATE_QUATERNION", "EXTENDED_SYS_STATE",
        "SYS_STATUS", "HOME_POSITION", "HEARTBEAT"}


def _counts(link, tap, tr, seconds: float) -> dict[str, int]:
    before = dict(link.stats.by_type)
    run(tap, tr, link, seconds)
    return {k: v - before.get(k, 0) for k, v in link.stats.by_type.items() if v - before.get(k, 0)}


def _intervals(tap, param2: float) -> set[str]:
    """Names of the messages whose SET_MESSAGE_INTERVAL the link sent with this param2."""
    return {mavlink.mavlink_map[int(m.param1)].msgname for m in tap.sent("COMMAND_LONG")
            if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and m.param2 == param2}


def test_px4_unread_streams_stop_at_connect_and_come_back_at_close():
    tap, tr, link = make("px4")
    run(tap, tr, link, 1.1)
    link.request_telemetry(100.0, tap.t_s)
    run(tap, tr, link, 0.5)                      # the stops take effect
    seen = _counts(link, tap, tr, 2.0)
    assert _intervals(tap, -1.0) == STOPPED
    assert not STOPPED & set(seen), seen
    assert KEPT <= set(seen), KEPT - set(seen)
    assert seen["ATTITUDE_QUATERNION"] >= 190 and seen["LOCAL_POSITION_NED"] >= 90   # what was asked for

    link.close()
    assert _intervals(tap, 0.0) == STOPPED and link.stopped_streams == []
    dec = mavlink.MAVLink(None)
    dec.robust_parsing = True
    got = [m.get_type() for m in dec.parse_buffer(tap.advance(1.0)) or []]
    # PX4's onboard-link defaults again (AUTOPILOTS.md): ATTITUDE 100 Hz, GLOBAL_POSITION_INT 50, ODOMETRY 30
    assert got.count("ATTITUDE") == pytest.approx(100, abs=2)
    assert got.count("GLOBAL_POSITION_INT") == pytest.approx(50, abs=2)
    assert got.count("ODOMETRY") == pytest.approx(30, abs=2)


def test_attitude_is_kept_when_it_is_the_only_attitude():
    """An autopilot without ATTITUDE_QUATERNION: the link flies on ATTITUDE and does not stop it."""
    tap, tr, link = make("px4")
    tap.downlink = drop_messages("ATTITUDE_QUATERNION")
    run(tap, tr, link, 1.1)
    link.request_telemetry(100.0, tap.t_s)
    obs = run(tap, tr, link, 1.0)
    assert len(obs) >= 90 and "ATTITUDE" not in _intervals(tap, -1.0)
    assert link.stats.by_type["ATTITUDE"] >= 90


def test_ardupilot_streams_stop_with_p3_zero_and_restore_to_its_default():
    """ArduPilot sends none of them until asked (its default rate is 0): the stops are accepted
    (param3 = 0, else DENIED) and a restore leaves them off."""
    tap, tr, link = make("ardupilot", boot_position_delay_s=0.5)
    run(tap, tr, link, 1.1)
    link.request_telemetry(50.0, tap.t_s)
    run(tap, tr, link, 1.0)
    stops = [m for m in tap.sent("COMMAND_LONG") if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
             and m.param2 == -1.0]
    assert stops and all(m.param3 == 0.0 for m in stops)
    assert link.stats.by_type.get("GLOBAL_POSITION_INT", 0) == 0 and link.stats.by_type.get("ODOMETRY", 0) == 0
    link.close()
    assert tap.sim.endpoint.streams.interval_us("ODOMETRY") == 0
    assert tap.sim.endpoint.streams.interval_us("GLOBAL_POSITION_INT") == 0
