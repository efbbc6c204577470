"""Own logs: recorded exactly, replayed bit for bit, readable after a crash."""

import json
import math

from hypothesis import given, settings, strategies as st

from offboard.config import load_config
from offboard.control.controller import Controller
from offboard.logs import format as fmt
from offboard.logs.reader import OwnLog
from offboard.logs.recorder import FlightRecorder
from offboard.logs.replay import replay, resolve_config
from offboard.logs.sources import open_log
from offboard.logs.synthetic import synthetic_flight
from offboard.types import Command, ControllerStatus, Observation

import pytest

pytestmark = pytest.mark.unit  # files and the controller only: no SITL, no sockets

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
v3 = st.tuples(floats, floats, floats)


@settings(max_examples=200, deadline=None)
@given(t=floats, q=st.tuples(floats, floats, floats, floats), w=v3, v=v3,
       b=st.none() | st.lists(v3, min_size=1, max_size=5).map(tuple), p=st.none() | v3, a=st.none() | v3)
def test_observation_round_trips_every_float_bit_for_bit(t, q, w, v, b, p, a):
    o = Observation(t, q, w, v, b, p, a)
    back = fmt.decode_observation(json.loads(fmt.encode_observation(o)))
    flat = lambda x: [x.t_s, *x.q_wxyz, *x.rate_frd_rad_s, *x.vel_ned_m_s,  # noqa: E731
                      *(c for bb in (x.bearings_frd or ()) for c in bb), *(x.pos_ned_m or ()), *(x.accel_frd_m_s2 or ())]
    assert [math.copysign(1, y) if y == 0 else y for y in flat(o) if y == y] == \
           [math.copysign(1, y) if y == 0 else y for y in flat(back) if y == y]
    assert [y != y for y in flat(o)] == [y != y for y in flat(back)]
    assert (o.bearings_frd is None) == (back.bearings_frd is None)


def test_status_and_command_round_trip_including_nan():
    s = ControllerStatus(1.0000000000000002, (0.1, -0.2, 1e-300), (math.inf, -0.0, 3.0), (0.0,) * 3, (5e-324, 1.0, 2.0),
                         math.nan, 9.80665, -0.0, (1.0, 2.0, 3.0), 0.1, 0.5, 19.6133, 5, {"fault": "x nan inf"})
    back = fmt.decode_status(json.loads(fmt.encode_status(s)))
    assert back.delta1 == s.delta1 and back.delta2 == s.delta2 and back.delta4 == s.delta4
    assert math.isnan(back.L) and back.saturation == 5 and back.extra == {"fault": "x nan inf"}
    assert math.copysign(1.0, back.udot_n_s) == -1.0
    c = Command(0.1 + 0.2, (1 / 3, -2 / 3, 1e-17), 0.30000000000000004)
    assert fmt.decode_command(json.loads(fmt.encode_command(c))) == c


def test_replay_reproduces_every_command_bit_for_bit(flight):
    path, summary = flight
    src = open_log(path)
    res = replay(src, resolve_config(src, None))
    assert res.samples == summary["ticks"]
    assert res.steps == summary["steps"] > 500  # the hold ticks (no controller step) are not re-stepped
    assert res.commands_compared == summary["steps"]
    assert res.mismatches == 0 and res.status_mismatches == 0 and res.max_abs_difference == 0.0
    assert res.resets == 2  # takeoff -> servo, hold -> servo
    assert res.log_error is None and src.summary["steps"] == summary["steps"]


def test_replay_infers_resets_when_the_runtime_does_not_record_them(tmp_path):
    synthetic_flight(tmp_path / "f", record_resets=False, tlog=False, duration_s=8.0)
    src = open_log(tmp_path / "f")
    res = replay(src, resolve_config(src, None))
    assert res.commands_compared > 400 and res.mismatches == 0 and res.status_mismatches == 0


def test_replay_with_another_config_reports_the_differences(flight):
    path, _ = flight
    src = open_log(path)
    cfg = resolve_config(src, None).replace(gains={"k1": 2.0})
    res = replay(src, cfg)
    assert res.mismatches > 0 and res.max_abs_difference > 1e-6
    assert res.first_mismatch["recorded"] != res.first_mismatch["recomputed"]


def test_a_log_never_closed_is_readable_and_replays(tmp_path):
    from offboard.safety.envelope import clamp_to_envelope

    """A crash: the recorder is dropped without close(); every record written is there."""
    cfg = load_config(None)
    rec = FlightRecorder(tmp_path / "crash", cfg, {"hover_thrust_norm": 0.5})
    ctrl = Controller(cfg)
    from offboard.frames import euler_to_quat
    cmds = []
    for k in range(50):
        b = ((0.2, 0.2, 0.96), (0.2, -0.2, 0.96), (-0.2, -0.2, 0.96), (-0.2, 0.2, 0.96))
        o = Observation(k * 0.01, euler_to_quat(0.01 * k, 0.0, 0.0), (0.01, 0.0, 0.0), (0.0, 0.1, 0.0), b, (0, 0, -2), None)
        rec.observation(o)
        c, s = ctrl.step(o)
        c = clamp_to_envelope(c, o, cfg.limits, ctrl.estimator.hover_norm)[0]  # what goes on the wire
        rec.status(s)
        rec.command(c)
        cmds.append(c)
    # no close(): the process died here
    log = OwnLog(tmp_path / "crash")
    kinds = [k for k, _ in log.events()]
    assert kinds.count("o") == 50 and kinds.count("c") == 50 and log.error is None and log.summary is None
    res = replay(open_log(tmp_path / "crash"), cfg)
    assert res.commands_compared == 50 and res.mismatches == 0


def test_recorder_refuses_to_overwrite_and_survives_a_closed_file(tmp_path, capsys):
    cfg = load_config(None)
    rec = FlightRecorder(tmp_path / "a", cfg, {})
    try:
        FlightRecorder(tmp_path / "a", cfg, {})
        raise AssertionError("second recorder on the same folder was accepted")
    except Exception as exc:  # LogError
        assert "already exists" in str(exc)
    rec._f.close()  # simulate the file going away under the runtime
    rec.command(Command(0.0, (0.0, 0.0, 0.0), 0.5))  # must not raise
    assert rec.failed and "stopped recording" in capsys.readouterr().err
    rec.close({})


def test_an_observation_with_its_frames_capture_is_read_back(tmp_path):
    """A camera with a latency: the observation carries the frame's capture (time, NED bearings,
    None for a point not seen) as a tenth item; the reader takes it back, it is not corrupt."""
    cfg = load_config(None)
    rec = FlightRecorder(tmp_path / "cap", cfg, {"hover_thrust_norm": 0.5})
    b = ((0.2, 0.2, 0.96), (0.2, -0.2, 0.96), (-0.2, -0.2, 0.96), (-0.2, 0.2, 0.96))
    cap = (0.9, ((0.21, 0.2, 0.955), None, (-0.19, -0.2, 0.96), (-0.2, 0.21, 0.955)))
    o = Observation(1.0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), b, (0.0, 0.0, -2.0), None,
                    bearings_capture=cap)
    rec.observation(o)
    rec.close()
    log = OwnLog(tmp_path / "cap")
    obs = [x for k, x in log.events() if k == "o"]
    assert log.error is None and obs == [o]
