"""SET_POSITION_TARGET_LOCAL_NED on the emulated autopilots: PX4 OFFBOARD and ArduPilot GUIDED
fly position and velocity targets with their own cascades (PX4 / PSC defaults), with each
autopilot's type_mask and frame rules, signal and timeout behaviour."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from offboard.frames import tilt_rad
from sitl.position_control import ARDUPILOT_CASCADE, PX4_CASCADE
from tests.sitl.helpers import ap_airborne, px4_airborne

pytestmark = pytest.mark.lockstep

POS_ONLY = 0b0000_1111_1111_1000      # 4088: x, y, z used; velocity, accel, yaw rate ignored
VEL_ONLY = 0b0000_1111_1100_0111      # 4039: vx, vy, vz used
YAW_IGNORE = 1024


def target(c, mask, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), frame=1, yaw=0.0, yaw_rate=0.0):
    c.send(mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, *pos, *vel, 0.0, 0.0, 0.0, yaw, yaw_rate))


def stream(c, secs, hz=20.0, **kw):
    """Stream a target for secs; return the peak tilt (deg) and peak horizontal speed seen."""
    tilt = speed = 0.0
    for _ in range(int(round(secs * hz))):
        target(c, **kw)
        c.run(1.0 / hz)
        tr = c.sim.truth
        tilt = max(tilt, math.degrees(tilt_rad(tr.q_wxyz)))
        speed = max(speed, math.hypot(tr.vel_ned_m_s[0], tr.vel_ned_m_s[1]))
    return tilt, speed


def estimate(sim):
    """Where the autopilot believes it is (truth + its estimate error): what it servos."""
    p, w = sim.truth.pos_ned_m, sim.ap.wander
    return (p[0] + w[0], p[1] + w[1], p[2] + w[2])


def px4_offboard(**kw):
    # the subject is PX4's own cascade flying targets in its estimate's frame; estimate() knows
    # the position wander only, so the recorded velocity and heading errors are left out here
    kw.setdefault("estimate_errors", "position")
    sim, c = px4_airborne(**kw)
    p = sim.truth.pos_ned_m
    stream(c, 1.2, mask=POS_ONLY, pos=p)            # the offboard signal first, as PX4 asks
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == 0
    assert sim.mode_name == "OFFBOARD"
    return sim, c


def test_gains_are_the_autopilots_defaults():
    assert (PX4_CASCADE.kp_xy, PX4_CASCADE.kv_xy, PX4_CASCADE.ki_xy, PX4_CASCADE.kd_xy) == (0.95, 1.8, 0.4, 0.2)
    assert (PX4_CASCADE.kp_z, PX4_CASCADE.kv_z, PX4_CASCADE.ki_z) == (1.0, 4.0, 2.0)
    assert math.degrees(PX4_CASCADE.tilt_max_rad) == pytest.approx(45.0) and PX4_CASCADE.vmax_xy == 12.0
    assert (ARDUPILOT_CASCADE.kp_xy, ARDUPILOT_CASCADE.kv_xy, ARDUPILOT_CASCADE.ki_xy,
            ARDUPILOT_CASCADE.kd_xy, ARDUPILOT_CASCADE.kv_z) == (1.0, 2.0, 1.0, 0.5, 5.0)
    assert math.degrees(ARDUPILOT_CASCADE.tilt_max_rad) == pytest.approx(30.0)


def test_px4_position_target_is_reached_within_the_tilt_limit():
    sim, c = px4_offboard(pos_wander_std_m=(0.0, 0.0))
    goal = (3.0, -2.0, -4.0)
    tilt, _ = stream(c, 10.0, mask=POS_ONLY, pos=goal)
    assert math.dist(estimate(sim), goal) < 0.1
    assert tilt <= 45.0 + 3.0
    assert sim.mode_name == "OFFBOARD"


def test_px4_velocity_target_is_tracked():
    """Velocity only: no height hold (the vertical integrator's transient drifts it a little)."""
    sim, c = px4_offboard()
    z0 = sim.truth.pos_ned_m[2]
    stream(c, 4.0, mask=VEL_ONLY, vel=(1.0, 0.5, 0.0))
    v = sim.truth.vel_ned_m_s
    assert v[0] == pytest.approx(1.0, abs=0.1) and v[1] == pytest.approx(0.5, abs=0.1)
    assert abs(v[2]) < 0.1 and abs(sim.truth.pos_ned_m[2] - z0) < 0.4


def test_px4_body_ned_velocity_is_rotated_by_heading_and_positions_are_ignored():
    sim, c = px4_offboard()
    # yaw 90 deg: body forward is east; the position fields of a BODY_NED target are not used
    stream(c, 4.0, mask=0b0000_0011_1100_0000, frame=8, pos=(50.0, 50.0, -20.0), vel=(1.0, 0.0, 0.0),
           yaw=math.pi / 2)
    v = sim.truth.vel_ned_m_s
    assert v[1] == pytest.approx(1.0, abs=0.15) and abs(v[0]) < 0.15
    assert sim.truth.pos_ned_m[2] > -5.0


def test_type_mask_per_axis_on_px4_all_or_none_on_ardupilot():
    """Only the x-position bit set: PX4 leaves x to the velocity field (0 here: stops along x),
    ArduPilot still uses all three positions."""
    mask = 0b0000_1111_1100_0001     # x ignored; y, z, vx, vy, vz used (accel, yaw rate ignored)
    sim, c = px4_offboard(pos_wander_std_m=(0.0, 0.0))
    x0 = sim.truth.pos_ned_m[0]
    stream(c, 8.0, mask=mask, pos=(5.0, 1.0, -3.0))
    p = sim.truth.pos_ned_m
    assert abs(p[0] - x0) < 0.3 and p[1] == pytest.approx(1.0, abs=0.15)
    sim, c = ap_airborne()
    stream(c, 8.0, mask=mask, pos=(5.0, 1.0, -3.0))
    p = sim.truth.pos_ned_m
    assert p[0] == pytest.approx(5.0, abs=0.2) and p[1] == pytest.approx(1.0, abs=0.15)


def test_px4_position_targets_are_the_offboard_signal():
    sim, c = px4_airborne()
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == 1        # no signal yet: TEMPORARILY_REJECTED
    stream(c, 1.2, mask=POS_ONLY, pos=sim.truth.pos_ned_m)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == 0
    c.run(sim.params["COM_OF_LOSS_T"] + 0.2)                 # stream stops: the loss failsafe
    assert sim.mode_name == "AUTO.RTL"


def test_px4_unsupported_frame_is_refused_with_its_statustext():
    sim, c = px4_offboard()
    before = sim.ap.rejected
    target(c, POS_ONLY, frame=7, pos=(1.0, 0.0, 0.0))
    c.run(0.05)
    assert sim.ap.rejected == before + 1
    texts = [m.text for m in c.msgs if m.get_type() == "STATUSTEXT"]
    assert any("coordinate frame 7" in t for t in texts)   # 50-char STATUSTEXT


def test_non_finite_used_fields_are_rejected_and_the_target_kept():
    sim, c = px4_offboard()
    stream(c, 3.0, mask=POS_ONLY, pos=(1.0, 0.0, -3.0))
    before = sim.ap.rejected
    target(c, POS_ONLY, pos=(math.nan, 0.0, -3.0))
    c.run(0.05)
    assert sim.ap.rejected == before + 1
    assert sim.ap.target.pos_ned_m == (1.0, 0.0, -3.0)


def test_ardupilot_guided_position_target_and_offset_frame():
    sim, c = ap_airborne()
    p0 = sim.truth.pos_ned_m
    # LOCAL_OFFSET_NED: relative to where it is when the target arrives (sent once: no timeout)
    target(c, POS_ONLY, frame=7, pos=(2.0, 0.0, -1.0))
    c.run(10.0)
    p = sim.truth.pos_ned_m
    assert math.dist(p, (p0[0] + 2.0, p0[1], p0[2] - 1.0)) < 0.15
    assert sim.mode_name == "GUIDED"


def test_ardupilot_velocity_target_times_out_after_guid_timeout():
    sim, c = ap_airborne()
    stream(c, 2.0, mask=VEL_ONLY, vel=(1.0, 0.0, 0.0))
    assert sim.truth.vel_ned_m_s[0] > 0.7
    c.run(sim.params["GUID_TIMEOUT"] + 6.0)
    assert any("guided velocity timeout" in e for _, e in sim.events)
    assert math.hypot(*sim.truth.vel_ned_m_s[:2]) < 0.1
    assert sim.mode_name == "GUIDED"


def test_ardupilot_ignores_targets_outside_guided():
    sim, c = ap_airborne(rc_present=True)
    sim.pilot_set_mode("LOITER")
    p0 = sim.truth.pos_ned_m
    stream(c, 3.0, mask=POS_ONLY, pos=(p0[0] + 3.0, p0[1], p0[2]))
    assert math.dist(sim.truth.pos_ned_m, p0) < 0.2
    assert sim.ap.target is None


def test_targets_are_flown_in_the_estimates_frame():
    """The vehicle settles where its estimate (what telemetry reports) is on the setpoint, so
    its truth is off by the estimate's error, as on a real autopilot."""
    sim, c = px4_offboard(seed=0)
    goal = (1.0, 1.0, -3.0)
    stream(c, 10.0, mask=POS_ONLY, pos=goal)
    w = sim.ap.wander
    assert math.hypot(w[0], w[1]) > 0.4                        # seed 0 has a large error now
    # the cascade lags the moving estimate a little (its error drifts at ~0.2 m/s)
    assert math.dist(estimate(sim), goal) < 0.25
    assert math.dist(sim.truth.pos_ned_m, goal) > 0.4
