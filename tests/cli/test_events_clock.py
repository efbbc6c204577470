"""Events on the vehicle clock: the new records (t vehicle, t_host beside it), old logs that
mixed clocks (mapped and said so), failsafes that were servo-relative, the order, and .tlog
mode names."""

import pytest

from offboard.logs.events import Event, align, parse
from offboard.logs.series import FlightSeries

pytestmark = pytest.mark.unit


def test_parse_accepts_every_layout():
    assert parse("tr", [1.5, "a", "b", "why"]) == Event(1.5, "tr", ("a", "b", "why"))
    e = parse("tr", [1.5, 700.2, "a", "b", "why"])
    assert (e.t, e.t_host, e.texts) == (1.5, 700.2, ("a", "b", "why"))
    e = parse("fs", [9.0, 705.0, 2.5, "target-lost", "hold", "msg"])
    assert (e.t_host, e.t_servo, e.texts[0]) == (705.0, 2.5, "target-lost")
    e = parse("fs", [9.0, "target-lost", "hold", "msg", {"t_host": 705.0, "t_servo": None}])
    assert (e.t_host, e.t_servo, e.text()) == (705.0, None, "FAILSAFE target-lost: hold")
    assert parse("tr", [None, "a", "b", ""]) is None


def test_parse_reads_format_version_2():
    e = parse("tr", [None, "connect", "telemetry", "px4 system 1", 706.4])
    assert (e.t, e.t_host, e.texts) == (None, 706.4, ("connect", "telemetry", "px4 system 1"))
    e = parse("fs", [9.0, "target-lost", "level hold", "not seen", 709.5, 3.5])
    assert (e.t, e.t_host, e.t_servo, e.text()) == (9.0, 709.5, 3.5, "FAILSAFE target-lost: level hold")
    e = parse("fs", [2.0, "offboard-rejected", "handback", "refused", 702.5, None])
    assert (e.t_host, e.t_servo) == (702.5, None)


def test_new_records_are_kept_on_their_vehicle_time_and_sorted():
    evs = [parse("fs", [6.0, "target-lost", "hold", "", 706.0, 1.0]),
           parse("tr", [5.0, "engage", "servo", "", 705.0]), parse("tr", [6.0, "servo", "hold", "", 706.0]),
           parse("tr", [None, "connect", "telemetry", "", 700.0])]
    out = align(evs, 1.0, 20.0, legacy=False)
    assert [e.t for e in out.events] == [1.0, 5.0, 6.0, 6.0] and out.notes == []
    assert out.events[2].kind == "fs"  # same tick: the recorded order is kept
    assert align(evs, 1.0, 20.0).notes == []  # t_host present: recognised as version 2


def test_old_realtime_log_host_clock_is_mapped_by_the_first_setpoint():
    # as `fly` wrote them before: host monotonic (705 s ahead), failsafe relative to servo
    evs = [parse("tr", [706.49, "connect", "telemetry", ""]), parse("tr", [709.98, "acquire", "prestream", ""]),
           parse("tr", [711.30, "engage", "servo", ""]), parse("tr", [724.08, "servo", "handback", ""]),
           parse("fs", [4.8, "target-lost", "hold", ""])]
    out = align(evs, 1.06, 19.69, first_command_t=4.56)
    t = {e.text(): e.t for e in out.events}
    assert t["acquire -> prestream"] == pytest.approx(4.56)
    assert t["engage -> servo"] == pytest.approx(711.30 - 705.42)
    assert t["FAILSAFE target-lost: hold"] == pytest.approx(711.30 - 705.42 + 4.8)  # at the fault, not 4.8 s
    assert [e.t for e in out.events] == sorted(e.t for e in out.events)
    assert all(1.0 < e.t < 20.0 for e in out.events)
    assert any("host clock" in n for n in out.notes) and any("relative to the servo" in n for n in out.notes)


def test_old_lockstep_log_only_moves_the_relative_failsafe():
    evs = [parse("tr", [5.5, "takeoff", "servo", ""]), parse("tr", [11.0, "servo", "hold", ""]),
           parse("fs", [5.4, "target_lost", "hold", ""]), parse("tr", [15.0, "hold", "done", ""])]
    out = align(evs, 0.0, 15.0)
    fs = next(e for e in out.events if e.kind == "fs")
    assert fs.t == pytest.approx(10.9) and fs.t_servo == 5.4
    # an absolute failsafe after the engagement (as the synthetic log writes) stays where it is
    evs[2] = parse("fs", [11.0, "target_lost", "hold", ""])
    assert next(e for e in align(evs, 0.0, 15.0).events if e.kind == "fs").t == 11.0
    assert not any("host clock" in n for n in out.notes)


def test_without_an_anchor_the_first_event_meets_the_first_sample():
    evs = [parse("tr", [900.0, "connect", "telemetry", ""]), parse("tr", [905.0, "telemetry", "takeoff", ""])]
    out = align(evs, 2.0, 30.0)
    assert [e.t for e in out.events] == [2.0, 7.0] and "first sample" in out.notes[0]


def test_series_finish_fills_the_events_in_order():
    s = FlightSeries()
    s.obs_t = [1.0, 2.0, 19.0]
    s.cmd_t = [0.0, 4.5, 18.0]  # a stale hold is stamped 0.0: not the anchor
    s.add_event("tr", [715.0, "engage", "servo", ""])
    s.add_event("tr", [710.0, "acquire", "prestream", ""])
    s.finish()
    assert [round(t, 3) for t, _k, _x in s.events] == [4.5, 9.5]


def test_tlog_mode_names_come_from_the_dialect():
    from offboard.logs.tlog import _mode_name

    assert _mode_name((True, (6 << 16), 12)) == "OFFBOARD (armed)"
    assert _mode_name((False, (4 << 16) | (3 << 24), 12)) == "AUTO.LOITER (disarmed)"
    assert _mode_name((True, 20, 3)) == "GUIDED_NOGPS (armed)"
    assert _mode_name((True, 5, 0)) == "mode 5 (armed)"


def test_tlog_transitions_carry_names(tmp_path):
    """A .tlog with a PX4 vehicle switching POSCTL -> OFFBOARD: the event says so in words."""
    import struct

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from offboard.logs.sources import open_log

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    out = bytearray()
    for i in range(20):
        t_ms = 1000 + 10 * i
        mode = (3 << 16) if i < 10 else (6 << 16)
        msgs = [mav.heartbeat_encode(2, 12, 129, mode, 4),
                mav.attitude_quaternion_encode(t_ms, 1, 0, 0, 0, 0, 0, 0),
                mav.local_position_ned_encode(t_ms, 0, 0, -2, 0, 0, 0)]
        for m in msgs:
            out += struct.pack(">Q", 1_700_000_000_000_000 + t_ms * 1000) + m.pack(mav)
    (tmp_path / "f.tlog").write_bytes(bytes(out))
    events = [p for k, p in open_log(tmp_path / "f.tlog").events() if k == "tr"]
    assert events and events[0][1] == "POSCTL (armed)" and events[0][2] == "OFFBOARD (armed)"


def test_an_old_realtime_log_is_mapped_onto_the_vehicle_clock(tmp_path):
    """A real `sim --link udp --fault target-loss@3:1` log of format version 1 (before the
    clocks were unified; thinned to every 10th tick): transitions on the host clock (~1063 s)
    and the failsafe relative to engagement (0.5 s) while samples run 0-10 s."""
    from pathlib import Path

    from offboard.logs.plot import plot_log, series_from_own_log
    from offboard.logs.sources import open_log

    old = Path(__file__).parent / "data" / "v1-realtime-udp-target-loss.jsonl.xz"
    s = series_from_own_log(open_log(old))
    raw = {e.text(): e.t for e in s.raw_events}
    assert raw["engage -> servo"] > 1000.0 and raw["FAILSAFE target-lost: level hold, then hold"] < 5.0
    t = {x: tt for tt, _k, x in s.events}
    servo, fs = t["engage -> servo"], t["FAILSAFE target-lost: level hold, then hold"]
    assert s.obs_t[0] <= servo <= s.obs_t[-1]
    assert fs == pytest.approx(servo + 3.0 + 0.5, abs=0.05)  # fault at 3 s, 0.5 s target timeout
    assert [x for x, _k, _t in s.events] == sorted(x for x, _k, _t in s.events)
    assert any("host clock" in n for n in s.notes) and any("relative to the servo" in n for n in s.notes)
    assert plot_log(old, tmp_path / "old.png").stat().st_size > 10_000


def test_ulg_and_bin_modes_are_named():
    from pathlib import Path

    from offboard.logs.sources import open_log

    data = Path(__file__).resolve().parents[1] / "data" / "logs"
    ulg = [p[1:3] for k, p in open_log(data / "px4-1.18-sih-sysid.ulg").events() if k == "tr"]
    assert ["AUTO.LOITER", "OFFBOARD"] in ulg and ["OFFBOARD", "AUTO.LOITER"] in ulg
    binl = [p[1:3] for k, p in open_log(data / "arducopter-4.7dev-sysid.bin").events() if k == "tr"]
    assert ["GUIDED", "GUIDED_NOGPS"] in binl
