"""One time base: the clocks, the log's records on vehicle time with host time beside them,
events written as they happen, and a real-time flight's log checked record by record."""

from __future__ import annotations

import json
import socket

import pytest

from offboard.logs import format as fmt
from offboard.logs.recorder import FlightRecorder, new_log_dir
from offboard.runtime.clock import MonotonicClock, SimClock, as_clock


@pytest.mark.unit
def test_clocks():
    c = SimClock(2.0)
    assert c.now() == 2.0 and c.advance(0.5) == 2.5
    c.set(2.0)  # never backwards
    assert c.now() == 2.5
    m = MonotonicClock()
    a, b = m.now(), m.now()
    assert b >= a
    assert as_clock(lambda: 7.0).now() == 7.0 and as_clock(c) is c


@pytest.mark.unit
def test_new_log_dir_never_collides_in_the_same_second(tmp_path):
    a = new_log_dir(tmp_path, "sim", now=1_700_000_000.0)
    b = new_log_dir(tmp_path, "sim", now=1_700_000_000.0)
    assert a != b and a.is_dir() and b.is_dir() and b.name.endswith("-2")
    FlightRecorder(a, {}, {}).close()
    FlightRecorder(b, {}, {}).close()


@pytest.mark.unit
def test_events_are_written_as_they_happen_and_not_twice(tmp_path):
    rec = FlightRecorder(tmp_path / "log", {}, {})
    rec.event("tr", None, 0.5, "connect", "telemetry", "px4 system 1")
    rec.event("fs", 12.25, 13.0, "target-lost", "hold", "target not seen", t_servo_s=1.5)
    # read back while the recorder is still open: the records are on disk already
    lines = [json.loads(x) for x in (tmp_path / "log" / fmt.FLIGHT_FILE).read_text().splitlines()]
    assert lines[1] == ["tr", None, "connect", "telemetry", "px4 system 1", 0.5]
    assert lines[2] == ["fs", 12.25, "target-lost", "hold", "target not seen", 13.0, 1.5]
    rec.transition(0.5, "connect", "telemetry", "px4 system 1")  # the close-time replay: ignored
    rec.close({})
    lines = (tmp_path / "log" / fmt.FLIGHT_FILE).read_text().splitlines()
    assert sum(1 for x in lines if x.startswith('["tr"')) == 1


@pytest.mark.unit
def test_version_1_record_lengths_still_accepted():
    assert 5 == fmt.RECORD_LEN["tr"] and not (5 != fmt.RECORD_LEN["tr"]) and not (6 != fmt.RECORD_LEN["tr"])
    assert 4 != fmt.RECORD_LEN["tr"]
    old = ["o", 1.0, [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], None, None, None]
    assert fmt.decode_observation(old).t_host_s is None
    assert fmt.decode_observation(old + [3.5]).t_host_s == 3.5


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.realtime
def test_realtime_log_is_on_one_clock(tmp_path):
    """`sim --link udp` (real time, pymavlink over loopback, the SITL's server), with a
    target loss that trips the hold: every record's t lies on the vehicle clock within the
    samples' span, host-made records carry t_host, events are in order and the failsafe sits
    where it happened (after engagement by its t_servo, on the vehicle clock)."""
    from offboard.cli import main

    log = tmp_path / "log"
    out = tmp_path / "rt.json"
    rc = main(["sim", "--link", "udp", "--port", str(_free_port()), "--duration", "4", "--log", str(log),
               "--fault", "target-loss@1", "--json", str(out)])
    s = json.loads(out.read_text())
    assert s["log_dir"] == str(log)
    recs = [json.loads(x) for x in (log / fmt.FLIGHT_FILE).read_text().splitlines()]
    obs = [r for r in recs if r[0] == "o"]
    assert len(obs) > 200
    t_obs = [r[1] for r in obs]
    assert t_obs == sorted(t_obs), "samples out of order"
    lo, hi = t_obs[0], t_obs[-1]
    assert all(r[8] is not None for r in obs), "a sample without its host time"
    for r in recs:
        if r[0] in ("o", "s", "c", "hs"):
            assert lo - 1e-9 <= r[1] <= hi + 1.0, r   # hold commands may run ahead of the last sample
    ev = [r for r in recs if r[0] in ("tr", "fs")]
    assert [r[0] for r in ev].count("fs") >= 1 and ev[0][1] is None  # connect: before any sample
    stamped = [r for r in ev if r[1] is not None]
    assert all(lo - 1e-9 <= r[1] <= hi + 1.0 for r in stamped), stamped
    assert [r[1] for r in stamped] == sorted(r[1] for r in stamped), "events out of order (vehicle time)"
    hosts = [r[5] for r in ev]
    assert hosts == sorted(hosts), "events out of order (host time)"
    servo = next(r for r in ev if r[0] == "tr" and r[3] == "servo")
    fs = next(r for r in ev if r[0] == "fs")
    assert fs[2] == "target-lost" and fs[6] is not None
    # on the vehicle clock the failsafe is t_servo after the engagement (not t_servo after boot)
    assert fs[1] == pytest.approx(servo[1] + fs[6], abs=0.1)
    assert rc == 0 and s["outcome"] == "hold:target-lost", s["message"]
