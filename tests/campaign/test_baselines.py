"""The baseline laws on their own (pure, no SITL): setpoint encoding, IBVS and PBVS maths."""

from __future__ import annotations

import math

import pytest

from offboard.baselines.ibvs import IbvsParams, KinematicIbvs, level_image_points, level_points_from_ned
from offboard.baselines.pbvs import Pbvs, camera_in_pad
from offboard.baselines.setpoints import (MASK_POSITION, MASK_POSITION_YAW, MASK_VELOCITY_YAW_RATE, Envelope,
                                          PositionSetpoint, VelocitySetpoint, clamp_position, clamp_velocity,
                                          position_target_fields)
from offboard.control.features import desired_bearings_ned
from offboard.frames import euler_to_quat, mat_t_vec, quat_to_rot
from offboard.types import Observation
from offboard.vision.pnp import pad_pose

pytestmark = pytest.mark.unit
PAD = [(0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0)]
GOAL = (0.0, 0.0, -2.0)


def bearings_frd(pos, q):
    R = quat_to_rot(q)
    return tuple(mat_t_vec(R, b) for b in desired_bearings_ned(PAD, pos))


def obs_at(pos, q=(1.0, 0.0, 0.0, 0.0), t=0.0):
    return Observation(t, q, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), bearings_frd(pos, q), pos)


def test_masks_match_mavlink_type_mask_bits():
    assert MASK_VELOCITY_YAW_RATE == 1479 and MASK_POSITION == 3576 and MASK_POSITION_YAW == 2552
    f = position_target_fields(VelocitySetpoint(1.0, (0.5, -0.2, 0.1), 0.3))
    assert (f["type_mask"], f["coordinate_frame"], f["vx"], f["vy"], f["vz"], f["yaw_rate"]) == (1479, 1, 0.5, -0.2, 0.1, 0.3)
    f = position_target_fields(PositionSetpoint(1.0, (1.0, 2.0, -3.0), 0.5))
    assert (f["type_mask"], f["x"], f["y"], f["z"], f["yaw"]) == (2552, 1.0, 2.0, -3.0, 0.5)


def test_envelopes_clip_and_refuse_non_finite():
    env = Envelope(max_speed_xy_m_s=2.0, max_speed_z_m_s=1.0, max_yaw_rate_rad_s=1.0, max_step_m=5.0)
    v = clamp_velocity(VelocitySetpoint(0.0, (30.0, 40.0, -9.0), 5.0), env)
    assert math.hypot(*v.vel_ned_m_s[:2]) == pytest.approx(2.0) and v.vel_ned_m_s[2] == -1.0 and v.yaw_rate_rad_s == 1.0
    assert v.vel_ned_m_s[0] / v.vel_ned_m_s[1] == pytest.approx(0.75)
    assert clamp_velocity(VelocitySetpoint(0.0, (math.nan, 0.0, 0.0)), env) is None
    p = clamp_position(PositionSetpoint(0.0, (100.0, 0.0, -2.0)), (0.0, 0.0, -2.0), env)
    assert p.pos_ned_m == pytest.approx((5.0, 0.0, -2.0))
    assert clamp_position(PositionSetpoint(0.0, (math.inf, 0.0, 0.0)), (0.0, 0.0, 0.0), env) is None


def test_level_image_points_do_not_move_when_the_vehicle_tilts():
    pos = (0.4, -0.3, -2.5)
    level = level_image_points(bearings_frd(pos, (1.0, 0.0, 0.0, 0.0)), (1.0, 0.0, 0.0, 0.0))
    q = euler_to_quat(0.2, -0.15, 0.0)
    tilted = level_image_points(bearings_frd(pos, q), q)
    assert [c for p in tilted for c in p] == pytest.approx([c for p in level for c in p], abs=1e-9)


@pytest.mark.parametrize("depth_factor", [1.0, 0.5, 2.0])
def test_ibvs_converges_on_a_kinematic_camera(depth_factor):
    """Camera moved exactly by the velocity setpoint (and yawed by the yaw rate): the error
    decays to the goal from a yawed, offset start, even with the depth estimate off 2x."""
    s_star = level_points_from_ned(desired_bearings_ned(PAD, GOAL), 0.0)
    law = KinematicIbvs(s_star, IbvsParams(depth_est_m=2.0 * depth_factor))
    pos, yaw, dt = [1.2, -0.8, -3.0], 0.5, 0.02
    for k in range(int(30 / dt)):
        q = euler_to_quat(0.0, 0.0, yaw)
        sp = law.step(obs_at(tuple(pos), q, k * dt))
        assert sp is not None
        for i in range(3):
            pos[i] += sp.vel_ned_m_s[i] * dt
        yaw += sp.yaw_rate_rad_s * dt
    assert math.dist(pos, GOAL) < 0.01 and abs(yaw) < 0.01


def test_ibvs_holds_when_the_target_is_not_seen():
    law = KinematicIbvs(level_points_from_ned(desired_bearings_ned(PAD, GOAL), 0.0))
    o = Observation(0.0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None)
    assert law.step(o) is None


def test_pnp_recovers_the_camera_position():
    q = euler_to_quat(0.1, -0.05, 0.7)
    pos = (0.3, -0.4, -2.2)
    c, _ = camera_in_pad(bearings_frd(pos, q), PAD, pad_pose)
    assert c == pytest.approx(pos, abs=1e-6)


def test_pbvs_setpoint_is_the_goal_with_a_perfect_camera_and_estimate():
    law = Pbvs(GOAL, PAD, pad_pose)
    sp = law.step(obs_at((1.0, 0.5, -3.0), euler_to_quat(0.05, 0.02, 0.4)))
    assert sp.pos_ned_m == pytest.approx(GOAL, abs=1e-6)


def test_pbvs_offset_follows_the_estimate_frame():
    """The estimate 0.5 m off: the setpoint is shifted with it (the autopilot flies to its
    estimate), so the vehicle ends on the goal all the same."""
    law = Pbvs(GOAL, PAD, pad_pose)
    o = obs_at((1.0, 0.5, -3.0))
    o2 = Observation(o.t_s, o.q_wxyz, o.rate_frd_rad_s, o.vel_ned_m_s, o.bearings_frd, (1.5, 0.5, -3.0))
    assert law.step(o2).pos_ned_m == pytest.approx((0.5, 0.0, -2.0), abs=1e-6)


def test_wrong_marker_size_scales_a_metric_pbvs_goal_not_a_taught_one():
    big = [tuple(1.2 * c for c in p) for p in PAD]
    metric = Pbvs(GOAL, big, pad_pose)
    at_goal = camera_in_pad(bearings_frd(GOAL, (1.0, 0.0, 0.0, 0.0)), big, pad_pose)[0]
    taught = Pbvs(at_goal, big, pad_pose)
    # fixed points: the metric goal is where the 1.2x model says 2 m (truly 2 / 1.2 m), the
    # taught one is the true goal
    low = (0.0, 0.0, -2.0 / 1.2)
    assert metric.step(obs_at(low)).pos_ned_m == pytest.approx(low, abs=1e-6)
    assert taught.step(obs_at(GOAL)).pos_ned_m == pytest.approx(GOAL, abs=1e-6)
    assert metric.step(obs_at(GOAL)).pos_ned_m[2] > GOAL[2] + 0.3          # metric: it descends


def test_adapter_flies_either_baseline_and_holds():
    from offboard.baselines.adapter import BaselineController, desired_points_for, pbvs_goal_for

    ib = BaselineController("ibvs", desired_points=desired_points_for(PAD, GOAL))
    o = obs_at((1.0, 0.0, -3.0))
    sp = ib.step(o)
    assert isinstance(sp, VelocitySetpoint) and sp.vel_ned_m_s[0] < 0.0 and sp.vel_ned_m_s[2] > 0.0
    assert ib.hold(o).vel_ned_m_s == (0.0, 0.0, 0.0)
    taught = desired_points_for(PAD, GOAL, taught=(bearings_frd(GOAL, (1.0, 0.0, 0.0, 0.0)), (1.0, 0.0, 0.0, 0.0)))
    assert [c for p in taught for c in p] == pytest.approx([c for p in desired_points_for(PAD, GOAL) for c in p])
    pb = BaselineController("pbvs", goal_m=pbvs_goal_for(PAD, GOAL, pad_pose), model_points_m=PAD, solver=pad_pose)
    assert pb.step(o).pos_ned_m == pytest.approx(GOAL, abs=1e-6)
    lost = Observation(1.0, o.q_wxyz, o.rate_frd_rad_s, o.vel_ned_m_s, None, (1.0, 0.0, -3.0))
    assert pb.step(lost) is None
    assert pb.hold(lost).pos_ned_m == (1.0, 0.0, -3.0)
    with pytest.raises(ValueError):
        BaselineController("lqr")
