"""Logs the project did not write (.ulg, .bin) and the .tlog it did: what they hold comes out
as Observations (checked against an independent decode), and the law runs on every sample."""

import math

import numpy as np
import pytest

from offboard.config import load_config
from offboard.frames import quat_to_euler
from offboard.logs.features import VirtualCamera
from offboard.logs.replay import replay
from offboard.logs.sources import open_log
from offboard.safety.envelope import command_in_envelope

pytestmark = pytest.mark.unit  # files and the controller only: no SITL, no sockets


def _obs(src):
    return [p for k, p in src.events() if k == "o"]


def _f32(x):
    return float(np.float32(x))


def test_ulg_observations_match_pyulog(px4_ulg):
    from pyulog import ULog

    obs = _obs(open_log(px4_ulg))
    u = ULog(str(px4_ulg), ["vehicle_angular_velocity", "vehicle_attitude", "vehicle_local_position"])
    d = {x.name: x.data for x in u.data_list}
    av, att, lp = d["vehicle_angular_velocity"], d["vehicle_attitude"], d["vehicle_local_position"]
    first = max(att["timestamp"][0], lp["timestamp"][0])
    expected_t = [t / 1e6 for t in av["timestamp"] if t >= first]
    assert len(obs) == len(expected_t) > 2500 and [o.t_s for o in obs] == expected_t
    for k in (0, 700, 1500, len(obs) - 1):
        o = obs[k]
        i = int(np.nonzero(av["timestamp"] / 1e6 == o.t_s)[0][0])
        assert o.rate_frd_rad_s == tuple(float(av[f"xyz[{j}]"][i]) for j in range(3))
        ia = max(j for j in range(len(att["timestamp"])) if att["timestamp"][j] <= av["timestamp"][i])
        assert o.q_wxyz == tuple(float(att[f"q[{j}]"][ia]) for j in range(4))
        il = max(j for j in range(len(lp["timestamp"])) if lp["timestamp"][j] <= av["timestamp"][i])
        assert o.vel_ned_m_s == (float(lp["vx"][il]), float(lp["vy"][il]), float(lp["vz"][il]))
        assert o.pos_ned_m == (float(lp["x"][il]), float(lp["y"][il]), float(lp["z"][il]))
        # frame check: the quaternion's yaw is PX4's own heading (rad, NED)
        assert abs(math.remainder(quat_to_euler(o.q_wxyz)[2] - float(lp["heading"][il]), 2 * math.pi)) < 0.02
    assert min(o.pos_ned_m[2] for o in obs) < -1.5  # the flight took off (NED: up is negative)
    assert abs(obs[0].accel_frd_m_s2[2] + 9.8) < 0.3  # on the ground: specific force -g along body z


def test_bin_observations_match_dfreader(ardu_bin):
    from pymavlink import DFReader

    src = open_log(ardu_bin)
    obs = _obs(src)
    assert src.meta["hover_thrust_norm"] == pytest.approx(0.39, abs=1e-6)  # MOT_THST_HOVER
    r = DFReader.DFReader_binary(str(ardu_bin), zero_time_base=False)
    imu, q, kf, att = [], None, None, []
    while (m := r.recv_match(type=["IMU", "XKQ", "XKF1", "ATT"])) is not None:
        t = m.get_type()
        if t == "XKQ" and m.C == 0:
            q = (m.Q1, m.Q2, m.Q3, m.Q4)
        elif t == "XKF1" and m.C == 0:
            kf = m
        elif t == "ATT":
            att.append(m)
        elif t == "IMU" and m.I == 0 and q is not None and kf is not None:
            imu.append((m, q, kf))
    assert len(obs) == len(imu) > 600
    for k in (0, 200, 400, len(obs) - 1):
        m, qk, kfk = imu[k]
        o = obs[k]
        assert o.t_s == m.TimeUS / 1e6
        assert o.rate_frd_rad_s == (m.GyrX, m.GyrY, m.GyrZ) and o.accel_frd_m_s2 == (m.AccX, m.AccY, m.AccZ)
        assert o.q_wxyz == qk and o.vel_ned_m_s == (kfk.VN, kfk.VE, kfk.VD)
        # frame check: XKQ as (w,x,y,z) FRD->NED gives ArduPilot's own ATT yaw (deg)
        a = min(att, key=lambda x: abs(x.TimeUS - m.TimeUS))
        assert abs(math.remainder(math.degrees(quat_to_euler(o.q_wxyz)[2]) - a.Yaw, 360)) < 1.0
    assert min(o.pos_ned_m[2] for o in obs) < -3.0


@pytest.mark.parametrize("which", ["px4_ulg", "ardu_bin"])
def test_law_runs_on_every_sample_of_a_real_flight(which, request):
    path = request.getfixturevalue(which)
    cfg = load_config(None)
    src = open_log(path)
    res = replay(src, cfg, VirtualCamera(cfg, (0.0, 0.0, 0.0)), collect=True)
    assert res.samples > 600 and res.steps == res.samples
    assert res.in_envelope == res.steps  # every command finite and inside the limits
    assert res.holds < res.steps * 0.8  # the target was in view (and the law ran) for much of it
    s = res.series
    assert len(s.cmd_t) == res.steps and all(math.isfinite(x) for c in s.cmd_rate for x in c)
    assert all(command_in_envelope(type("C", (), {"rate_frd_rad_s": w, "thrust_norm": t})(), cfg.limits)
               for w, t in zip(s.cmd_rate, s.cmd_thrust))


def test_project_tlog_replays_with_mavlink_values(flight):
    path, summary = flight
    from offboard.logs.reader import OwnLog
    from pymavlink import mavutil

    own = [p for k, p in OwnLog(path).events() if k == "o"]
    tsrc = open_log(path / "mavlink.tlog")
    tobs = _obs(tsrc)
    assert tsrc.error is None and len(tobs) >= len(own) - 1
    by_t = {o.t_s: o for o in own}
    for o in tobs[::97]:
        r = by_t[o.t_s]  # same vehicle-clock times (ms grid)
        assert o.q_wxyz == tuple(_f32(x) for x in r.q_wxyz)
        assert o.rate_frd_rad_s == tuple(_f32(x) for x in r.rate_frd_rad_s)
        # velocity, position and IMU of a tick are sent after its attitude: the observation
        # built at attitude time k carries the latest ones before it, those of tick k-1
        prev = own[[x.t_s for x in own].index(o.t_s) - 1]
        assert o.vel_ned_m_s == tuple(_f32(x) for x in prev.vel_ned_m_s)
        assert o.pos_ned_m == tuple(_f32(x) for x in prev.pos_ned_m)
        assert o.accel_frd_m_s2 == tuple(_f32(x) for x in prev.accel_frd_m_s2)
    # a standard tlog: pymavlink itself reads every packet, with our timestamps
    mlog = mavutil.mavlink_connection(str(path / "mavlink.tlog"), dialect="ardupilotmega")
    n, sat = 0, 0
    while (m := mlog.recv_match()) is not None:
        if m.get_type() == "BAD_DATA":
            raise AssertionError(f"pymavlink found bad data in our tlog: {m}")
        n += 1
        sat += m.get_type() == "SET_ATTITUDE_TARGET"
        assert m._timestamp > 1e9  # Unix seconds
    assert n == tsrc.packets and sat == summary["ticks"]
    cfg = load_config(None)
    res = replay(open_log(path / "mavlink.tlog"), cfg, VirtualCamera(cfg, summary["target_ned_m"]))
    assert res.steps == len(tobs) and res.in_envelope == res.steps and res.holds == 0
