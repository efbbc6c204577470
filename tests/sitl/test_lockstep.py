"""Autopilot emulation in lockstep: identity on the wire, commands, refusals, offboard rules."""

from __future__ import annotations

import math
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.server import SimVehicle
from tests.sitl.helpers import Client, ap_airborne, height, px4_airborne

pytestmark = pytest.mark.lockstep

ACC, TEMP, DENIED, UNSUP, FAILED = 0, 1, 2, 3, 4


def test_px4_heartbeat_and_default_streams():
    sim = SimVehicle("px4", seed=0)
    c = Client(sim)
    c.run(2.0)
    hb = c.last("HEARTBEAT")
    assert hb.autopilot == mav.MAV_AUTOPILOT_PX4 and hb.type == mav.MAV_TYPE_QUADROTOR
    assert hb.custom_mode == (3 << 24) | (4 << 16)          # AUTO.LOITER
    assert not hb.base_mode & 128
    counts = {}
    for m in c.msgs:
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    # 2 s of PX4's onboard-link defaults
    assert counts["ATTITUDE"] == pytest.approx(200, abs=2)
    assert counts["ATTITUDE_QUATERNION"] == pytest.approx(100, abs=2)
    assert counts["HIGHRES_IMU"] == pytest.approx(100, abs=2)
    assert counts["LOCAL_POSITION_NED"] == pytest.approx(60, abs=2)
    assert counts["ODOMETRY"] == pytest.approx(60, abs=2)
    assert "EXTENDED_SYS_STATE" in counts and "SYS_STATUS" in counts
    att = [m for m in c.msgs if m.get_type() == "ATTITUDE"]
    assert att[-1].time_boot_ms == pytest.approx(2000, abs=10)
    assert c.last("EXTENDED_SYS_STATE").landed_state == 1


def test_ardupilot_heartbeat_only_until_asked_then_streams():
    sim = SimVehicle("ardupilot", seed=0)
    c = Client(sim)
    c.run(3.0)
    types = {m.get_type() for m in c.msgs}
    assert types == {"HEARTBEAT", "STATUSTEXT"}      # booting: the pre-arm failure is reported
    hb = c.last("HEARTBEAT")
    assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == 0   # STABILIZE
    # p3 must be 0 on ArduPilot
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 10000, 1) == DENIED
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 10000, 0) == ACC
    c.msgs.clear()
    c.run(1.0)
    n = sum(1 for m in c.msgs if m.get_type() == "ATTITUDE")
    assert n == pytest.approx(100, abs=2)


def test_px4_set_message_interval_honoured():
    sim = SimVehicle("px4", seed=0)
    c = Client(sim)
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 4000) == ACC
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ODOMETRY, -1) == ACC
    c.msgs.clear()
    c.run(1.0)
    assert sum(1 for m in c.msgs if m.get_type() == "ATTITUDE") == pytest.approx(250, abs=2)
    assert not any(m.get_type() == "ODOMETRY" for m in c.msgs)
    assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 99999, 4000) == DENIED


def test_request_message_autopilot_version_and_unknown_command():
    for ap in ("px4", "ardupilot"):
        c = Client(SimVehicle(ap))
        assert c.cmd(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ACC
        v = c.last("AUTOPILOT_VERSION")
        assert v is not None and v.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert c.cmd(mav.MAV_CMD_DO_FLIGHTTERMINATION, 1) == UNSUP


def test_px4_params_types_and_bytewise_int():
    c = Client(SimVehicle("px4"))
    c.send(mav.MAVLink_param_request_list_message(1, 1))
    got = {m.param_id: m for m in c.run(0.1) if m.get_type() == "PARAM_VALUE"}
    assert got["MPC_THR_HOVER"].param_value == pytest.approx(0.5)
    assert got["MPC_THR_HOVER"].param_type == mav.MAV_PARAM_TYPE_REAL32
    assert got["COM_OF_LOSS_T"].param_value == pytest.approx(1.0)
    assert got["MIS_TAKEOFF_ALT"].param_value == pytest.approx(2.5)
    ob = got["COM_RC_IN_MODE"]
    assert ob.param_type == mav.MAV_PARAM_TYPE_INT32
    assert struct.unpack("<i", struct.pack("<f", ob.param_value))[0] == 1      # bytewise, as PX4
    assert len(got) == got["MPC_THR_HOVER"].param_count
    # PARAM_SET of an INT32 sent bytewise
    v = struct.unpack("<f", struct.pack("<i", 4))[0]
    c.send(mav.MAVLink_param_set_message(1, 1, b"COM_RC_IN_MODE", v, mav.MAV_PARAM_TYPE_INT32))
    c.run(0.05)
    assert c.sim.params["COM_RC_IN_MODE"] == 4
    c.send(mav.MAVLink_param_request_read_message(1, 1, b"MPC_THR_HOVER", -1))
    assert any(m.get_type() == "PARAM_VALUE" and m.param_id == "MPC_THR_HOVER" for m in c.run(0.05))


def test_ardupilot_params_real32_and_set():
    c = Client(SimVehicle("ardupilot"))
    c.send(mav.MAVLink_param_request_read_message(1, 1, b"MOT_THST_HOVER", -1))
    pv = [m for m in c.run(0.05) if m.get_type() == "PARAM_VALUE"][0]
    assert pv.param_value == pytest.approx(0.39)
    c.send(mav.MAVLink_param_set_message(1, 1, b"GUID_OPTIONS", 8.0, mav.MAV_PARAM_TYPE_INT32))
    pv = [m for m in c.run(0.05) if m.get_type() == "PARAM_VALUE"][0]
    assert pv.param_id == "GUID_OPTIONS" and pv.param_value == 8.0      # C-cast float, not bytewise
    assert c.sim.params["GUID_TIMEOUT"] == 3.0


def test_px4_takeoff_nan_altitude_climbs_to_mis_takeoff_alt_and_holds():
    sim, c = px4_airborne()
    assert height(sim) == pytest.approx(2.5, abs=0.15)
    assert c.last("EXTENDED_SYS_STATE").landed_state == 2
    c.run(5.0)
    assert height(sim) == pytest.approx(2.5, abs=0.2)


def test_px4_offboard_rules():
    sim = SimVehicle("px4")
    c = Client(sim)
    c.run(0.2)
    # disarmed: the switch is accepted without a stream, but arming there is refused
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC
    assert sim.mode_name == "OFFBOARD"
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == TEMP
    assert not sim.armed
    # armed in flight: refused without a stream, accepted after ~1 s of setpoints
    sim, c = px4_airborne()
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == TEMP
    assert sim.mode_name == "AUTO.LOITER"
    c.stream(0.5, thrust=0.476)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == TEMP      # only 0.5 s so far
    c.stream(0.6, thrust=0.476)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC
    assert sim.mode_name == "OFFBOARD"
    # the two refusals said why, on the wire and in the events; then the switch happened
    refusals = [t for _, t in sim.events if t == "Switching to Offboard is currently not possible"]
    assert len(refusals) == 2
    texts = [m.text for m in c.msgs if m.get_type() == "STATUSTEXT"]
    assert texts.count("Switching to Offboard is currently not possible") == 2
    assert ("mode AUTO.LOITER -> OFFBOARD (commanded)" in [t for _, t in sim.events])
    # a 1 Hz stream is not a stream (gaps > 0.5 s)
    sim2, c2 = px4_airborne(seed=3)
    for _ in range(3):
        c2.sp(thrust=0.476)
        c2.run(0.9)
    assert c2.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == TEMP


def test_px4_rates_need_attitude_ignore_bit_and_move_the_vehicle():
    sim, c = px4_airborne()
    c.stream(1.2, thrust=0.476)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC
    z0 = sim.truth.pos_ned_m[2]
    c.stream(1.0, thrust=0.62)
    assert sim.truth.pos_ned_m[2] < z0 - 0.4           # climbs above hover thrust
    z1 = sim.truth.pos_ned_m[2]
    assert sim.truth.vel_ned_m_s[2] < -0.8
    c.stream(2.0, thrust=0.36)
    assert sim.truth.vel_ned_m_s[2] > 0.8                  # below hover thrust: descends
    del z1
    c.stream(0.5, thrust=0.5)
    # roll rate 0.5 rad/s for 0.4 s: ~10 deg of roll (AUTOPILOTS.md: ~9.5)
    y0 = sim.truth.pos_ned_m[1]
    c.stream(0.4, rates=(0.5, 0.0, 0.0), thrust=0.5)
    w, x, y, z = sim.truth.q_wxyz
    roll = math.degrees(math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
    assert 6.0 < roll < 14.0
    c.stream(0.5, thrust=0.5)
    assert sim.truth.vel_ned_m_s[1] > 0.3 and sim.truth.pos_ned_m[1] > y0   # translates east
    # without bit 7 the quaternion is an attitude setpoint: level it
    c.stream(1.0, thrust=0.5, mask=0)
    w, x, y, z = sim.truth.q_wxyz
    assert abs(math.degrees(math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))) < 2.0


def test_px4_stream_loss_failsafe_rtl_land_disarm():
    sim, c = px4_airborne()
    c.stream(1.2, thrust=0.476)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC
    c.stream(1.0, thrust=0.476)
    t_last = sim.t_s - 0.02          # the stream sends, then runs 20 ms
    c.run(0.9)
    assert sim.mode_name == "OFFBOARD"               # COM_OF_LOSS_T = 1.0 s not yet elapsed
    c.run(0.3)
    assert sim.mode_name == "AUTO.RTL"
    t_fs = next(t for t, e in sim.events if "No offboard signal" in e)
    assert 1.0 <= t_fs - t_last <= 1.1
    assert any(m.get_type() == "STATUSTEXT" and "No offboard signal" in m.text for m in c.msgs)
    c.run(12.0)
    assert sim.landed and not sim.armed and not sim.crashed
    assert c.last("EXTENDED_SYS_STATE").landed_state == 1


def test_px4_stream_loss_time_follows_param():
    sim, c = px4_airborne(params={"COM_OF_LOSS_T": 2.5})
    c.stream(1.2, thrust=0.476)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC
    c.run(2.3)
    assert sim.mode_name == "OFFBOARD"
    c.run(0.4)
    assert sim.mode_name == "AUTO.RTL"


def test_px4_arming_refused_in_land_mode_and_disarm_in_air_refused():
    sim = SimVehicle("px4")
    c = Client(sim)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4, 6) == ACC       # AUTO.LAND
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == TEMP
    sim, c = px4_airborne()
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0) == TEMP
    assert sim.armed
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 2) == DENIED  # not 0/1


def test_ardupilot_arming_refused_outside_armable_modes():
    sim = SimVehicle("ardupilot", boot_position_delay_s=0.0)
    c = Client(sim)
    for num in (9, 6, 17):       # LAND, RTL, BRAKE
        assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, num) == ACC
        assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == FAILED
        assert not sim.armed
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4) == ACC
    assert c.cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == FAILED     # not armed
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACC
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 99) == FAILED


def test_ardupilot_attitude_target_rules():
    sim, c = ap_airborne()
    assert sim.mode_name == "GUIDED"
    sim.pilot_set_mode("LOITER")
    n_msgs = len(c.msgs)
    c.stream(1.0, rates=(0.5, 0, 0), thrust=0.9)        # ignored outside guided, never an ACK
    assert not any(m.get_type() == "COMMAND_ACK" for m in c.msgs[n_msgs:])
    w, x, y, z = sim.truth.q_wxyz
    assert abs(2 * (w * x)) < 0.05 and height(sim) == pytest.approx(2.5, abs=0.3)
    sim.pilot_set_mode("GUIDED")
    before = sim.ap.rejected
    c.stream(0.5, rates=(0.5, 0, 0), thrust=0.5, mask=128 | 1)      # mixed rate mask
    c.stream(0.5, rates=(0.5, 0, 0), thrust=0.5, mask=128 | 64)     # throttle ignore
    assert sim.ap.rejected - before == 50
    w, x, y, z = sim.truth.q_wxyz
    assert abs(2 * w * x) < 0.05                                     # nothing was followed
    # thrust is a climb rate by default: 0.7 -> +1.0 m/s
    c.stream(2.0, thrust=0.7)
    assert -sim.truth.vel_ned_m_s[2] == pytest.approx(1.0, abs=0.15)
    c.stream(2.0, thrust=0.5)
    assert abs(sim.truth.vel_ned_m_s[2]) < 0.15
    # GUID_OPTIONS bit 3: throttle, takes effect at once
    c.send(mav.MAVLink_param_set_message(1, 1, b"GUID_OPTIONS", 8.0, mav.MAV_PARAM_TYPE_INT32))
    c.stream(1.0, thrust=0.5)
    assert -sim.truth.vel_ned_m_s[2] > 0.8          # 0.5 throttle > 0.365 true hover: climbs
    c.stream(1.5, thrust=0.25)
    assert sim.truth.vel_ned_m_s[2] > 0.5
    c.stream(0.5, thrust=0.365)
    y0 = sim.truth.pos_ned_m[1]
    c.stream(0.4, rates=(0.5, 0.0, 0.0), thrust=0.37)
    c.stream(0.5, thrust=0.37)
    assert sim.truth.vel_ned_m_s[1] > 0.3 and sim.truth.pos_ned_m[1] > y0


def test_ardupilot_guid_timeout_levels_and_holds_height():
    sim, c = ap_airborne(alt=3.0)
    c.stream(0.5, thrust=0.5)
    c.stream(0.3, rates=(0.4, 0.0, 0.0), thrust=0.5)
    t_last = sim.t_s - 0.02
    c.run(2.5)
    # the last setpoint (rates too) is held until GUID_TIMEOUT
    w, x, y, z = sim.truth.q_wxyz
    assert math.degrees(2 * math.asin(abs(x))) > 20
    assert not any("guided timeout" in e for _, e in sim.events)
    c.run(3.5)
    t_to = next(t for t, e in sim.events if "guided timeout" in e)
    assert 2.9 <= t_to - t_last <= 3.15
    h = height(sim)
    c.run(4.0)
    w, x, y, z = sim.truth.q_wxyz
    assert math.degrees(2 * math.asin(abs(x))) < 2.0             # level
    assert abs(height(sim) - h) < 0.3 and abs(sim.truth.vel_ned_m_s[2]) < 0.1   # holds height
    assert sim.mode_name == "GUIDED" and sim.armed and not sim.crashed


def test_pilot_stand_in_changes_mode_under_the_controller():
    sim, c = px4_airborne()
    c.stream(1.2, thrust=0.476)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC
    sim.pilot_set_mode("POSCTL")
    c.stream(2.0, rates=(0.5, 0, 0), thrust=0.9)       # the stream no longer acts
    hb = [m for m in c.msgs if m.get_type() == "HEARTBEAT"][-1]
    assert hb.custom_mode == 3 << 16
    assert height(sim) == pytest.approx(2.5, abs=0.4)
    assert ("pilot" in sim.events[-1][1]) or any("POSCTL (pilot)" in e for _, e in sim.events)
    with pytest.raises(ValueError):
        sim.pilot_set_mode("WARP_DRIVE")


def test_land_command_lands_and_disarms():
    sim, c = px4_airborne()
    assert c.cmd(mav.MAV_CMD_NAV_LAND, *([math.nan] * 7)) == ACC
    c.run(8.0)
    assert sim.landed and not sim.armed and not sim.crashed
    sim, c = ap_airborne()
    assert c.cmd(mav.MAV_CMD_NAV_LAND) == ACC
    c.run(9.0)
    assert sim.landed and not sim.armed and not sim.crashed and sim.mode_name == "LAND"


def test_ground_contact_rests_and_hard_impact_is_a_crash():
    sim = SimVehicle("px4")
    c = Client(sim)
    c.run(2.0)
    assert sim.truth.pos_ned_m[2] == 0.0 and sim.landed and not sim.crashed
    sim, c = px4_airborne()
    c.stream(1.2, thrust=0.476)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC
    c.stream(1.5, thrust=0.0)            # motors to zero at 2.5 m
    c.stream(1.0, thrust=0.0)
    assert sim.crashed and sim.truth.pos_ned_m[2] == pytest.approx(sim.vehicle.ground_d_m)


def test_hover_error_moves_the_true_hover_throttle():
    a = SimVehicle("px4", hover_error=0.0).vehicle
    b = SimVehicle("px4", hover_error=0.1).vehicle
    assert a.hover_true == pytest.approx(0.4759)
    assert b.hover_true == pytest.approx(0.4759 * 1.1)
    assert b.thrust_n_of(b.hover_true) == pytest.approx(9.80665, rel=1e-6)
    # curve not linear through zero: local gain below g / h
    h = a.hover_true
    gain = (a.thrust_n_of(h + 0.01) - a.thrust_n_of(h - 0.01)) / 0.02
    assert gain < 9.80665 / h
    with pytest.raises(ValueError):
        SimVehicle("px4", no_such_override=1)
    with pytest.raises(ValueError):
        SimVehicle("betaflight")


def test_lockstep_is_bit_for_bit_repeatable():
    def run(seed: int) -> bytes:
        sim, c = px4_airborne(seed=seed, gust_std_m_s=0.5)
        out = bytearray()
        for i in range(200):
            c.sp((0.1 * math.sin(i / 10), 0.0, 0.0), 0.47)
            out += sim.advance(0.01)
        return bytes(out) + repr(sim.truth).encode()
    a, b, d = run(7), run(7), run(8)
    assert a == b
    assert a != d


def test_px4_reported_position_wanders_like_sih_in_loiter():
    # the position wander alone (the recorded mode adds velocity and heading errors on top,
    # held against the recordings in tests/sitl/test_estimate_errors.py)
    sim, c = px4_airborne(seed=2, estimate_errors="position")
    c.msgs.clear()
    c.run(20.0)
    lp = [m for m in c.msgs if m.get_type() == "LOCAL_POSITION_NED"]
    xs, ys, zs = [m.x for m in lp], [m.y for m in lp], [m.z for m in lp]
    dev_h = max(max(abs(a - sum(xs) / len(xs)) for a in xs), max(abs(a - sum(ys) / len(ys)) for a in ys))
    dev_v = max(abs(a - sum(zs) / len(zs)) for a in zs)
    assert 0.2 < dev_h < 1.0            # SIH: up to +-0.6 m
    assert 0.04 < dev_v < 0.3           # SIH: up to +-0.13 m
    # the truth is held; the estimate is what wanders
    t = sim.truth.pos_ned_m
    assert abs(t[0] - 1.5) < 0.2 and abs(t[1] + 1.0) < 0.2


def test_sitl_command_runs_and_stops_by_itself(capsys):
    import argparse
    from sitl.harness.commands import sitl as command
    from sitl.harness.loopback import free_port

    port = free_port("tcp")
    p = argparse.ArgumentParser()
    command.add_arguments(p)
    args = p.parse_args(["--autopilot", "ardupilot", "--port", str(port), "--duration", "0.5"])
    assert command.run(args) == 0
    out = capsys.readouterr().out
    assert f"tcp:127.0.0.1:{port}" in out and "stopped" in out


def test_packet_sequence_numbers_step_by_one_as_an_autopilots_do():
    """MAVLink's seq counts every packet a component sends (a receiver finds lost ones from
    the gaps); the SITL's stayed 0."""
    dec = mav.MAVLink(None)
    dec.robust_parsing = True
    seqs = []
    v = SimVehicle("px4")
    for _ in range(100):
        seqs += [m.get_seq() for m in dec.parse_buffer(v.advance(0.01)) or [] if m.get_msgId() >= 0]
    assert len(seqs) > 300
    assert all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:]))
