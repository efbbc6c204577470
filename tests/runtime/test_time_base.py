"""One time base: the clocks, the log's records on vehicle time with host time beside them,
events written as they happen, and a real-time flight's log checked record by record."""

from __future__ import annotations

import json

import pytest

from offboard.logs import format as fmt
from offboard.logs.reader import OwnLog
from offboard.logs.recorder import FlightRecorder, new_log_dir
from offboard.runtime.clock import MonotonicClock, SimClock, as_clock
from sitl.harness.loopback import free_port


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
    rec.close({})
    lines = (tmp_path / "log" / fmt.FLIGHT_FILE).read_text().splitlines()
    assert sum(1 for x in lines if x.startswith('["tr"')) == 1


@pytest.mark.unit
def test_version_1_records_still_read(tmp_path):
    hdr = {"format": fmt.FORMAT_NAME, "version": 1}
    v1 = [["hdr", hdr], ["o", 1.0, [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], None, None, None],
          ["tr", 1.0, "servo", "hold", "target lost"], ["fs", 1.0, "target_lost", "hold", "not seen"]]
    (tmp_path / fmt.FLIGHT_FILE).write_text("".join(json.dumps(r) + "\n" for r in v1))
    log = OwnLog(tmp_path)
    assert [k for k, _ in log.events()] == ["o", "tr", "fs"] and log.error is None
    (tmp_path / fmt.FLIGHT_FILE).write_text("".join(json.dumps(r) + "\n" for r in v1 + [["tr", 1.0, "a", "b"]]))
    log = OwnLog(tmp_path)
    assert [k for k, _ in log.events()] == ["o", "tr", "fs"] and "expected 6" in str(log.error)
    old = ["o", 1.0, [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], None, None, None]
    assert fmt.decode_observation(old).t_host_s is None
    assert fmt.decode_observation(old + [3.5]).t_host_s == 3.5


@pytest.mark.realtime
def test_realtime_log_is_on_one_clock(tmp_path):
    """`sim --link udp` (real time, pymavlink over loopback, the SITL's server), with a
    target loss that trips the hold: every record's t lies on the vehicle clock within the
    samples' span, host-made records carry t_host, events are in order and the failsafe sits
    where it happened (after engagement by its t_servo, on the vehicle clock)."""
    from offboard.cli import main

    log = tmp_path / "log"
    out = tmp_path / "rt.json"
    rc = main(["sim", "--link", "udp", "--port", str(free_port()), "--duration", "4", "--log", str(log),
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


class _ListRecorder:
    def __init__(self):
        self.commands, self.events, self.obs = [], [], []

    def observation(self, o):
        self.obs.append(o)

    def status(self, s):
        pass

    def command(self, c):
        self.commands.append(c)

    def controller_reset(self, *a):
        pass

    def event(self, kind, t_s, t_host_s, *fields, t_servo_s=None):
        self.events.append((kind, t_s, t_host_s, fields, t_servo_s))


@pytest.mark.unit
def test_hold_under_stale_telemetry_is_stamped_on_the_vehicle_clock():
    """Telemetry stops during the servo (heartbeats go on): the failsafe and the hold commands
    carry the vehicle time it is now (last sample + host time since), not 0.0."""
    from offboard.config import load_config
    from offboard.runtime.machine import Mission, MissionParams
    from offboard.runtime.runner import FlightRunner
    from tests.runtime.fake_link import FakeLink

    cfg = load_config(None, autopilot="px4")
    link = FakeLink(autopilot="px4", mode_name="AUTO.LOITER", samples_until_s=6.0)
    rec = _ListRecorder()
    m = Mission(cfg, link, MissionParams(takeoff_alt_m=None, servo_duration_s=30.0))
    clock = SimClock(100.0)   # the host clock's origin is arbitrary: vehicle time starts at 0
    bearings = ((0.1, 0.0, 0.995), (-0.1, 0.0, 0.995), (0.0, 0.1, 0.995), (0.0, -0.1, 0.995))
    r = FlightRunner(m, link, clock, bearings=lambda o: bearings[: len(cfg.target.points_m)], recorder=rec,
                     goal_ned_m=(5.0, 0.0, -3.0), linger_s=0.0).run_lockstep(lambda dt: clock.advance(dt),
                                                                              cfg.control.rate_hz, 30.0)
    assert r.outcome == "hold:telemetry-stale", r.message
    fs = next(e for e in rec.events if e[0] == "fs")
    last_t = rec.obs[-1].t_s
    assert fs[1] > last_t and fs[1] == pytest.approx(last_t + cfg.safety.telemetry_timeout_s, abs=0.05)
    assert fs[2] == pytest.approx(100.0 + fs[1], abs=0.02) and fs[4] is not None  # the fake boots at its first poll
    stale = [c for c in rec.commands if c.t_s > last_t]
    assert stale and all(c.t_s > 0.0 for c in rec.commands)
    assert all(o.t_host_s is not None and o.t_host_s >= 100.0 for o in rec.obs)
    ev_t = [e[1] for e in rec.events if e[1] is not None]
    assert ev_t == sorted(ev_t)
