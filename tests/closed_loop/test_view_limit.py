"""The visibility limit (offboard/control/view.py): a rotation that would turn a target point out
of the camera's view is slowed before the edge, one that brings it in is left alone, and the
controller applies it (ArduPilot's (-0.04, 1.25, -0.5) start lost the target at the first roll)."""

import math

import pytest

from offboard.config import load_config
from offboard.control.controller import SAT_VIEW, Controller
from offboard.control.view import VIEW_MARGIN_DEG, view_limit
from offboard.types import Observation

pytestmark = pytest.mark.unit

DOWN = (0.0, 0.0, 1.0)
HALF = math.radians(75.0 - VIEW_MARGIN_DEG)


def _bearing(angle_deg: float):
    """A point angle_deg off the downward axis, to the west (body left when level at yaw 0)."""
    a = math.radians(angle_deg)
    return (0.0, -math.sin(a), math.cos(a))


def test_a_roll_that_turns_an_edge_point_out_is_slowed_to_the_room_left():
    b = _bearing(70.0)                      # 2 deg of room to the 72 deg limit, to the west
    # a roll to the left (negative) turns the downward camera to the west: the point moves out
    wx, wy, hit = view_limit(-2.0, 0.0, 0.0, [b], DOWN, HALF, 0.1)
    assert hit and wx == pytest.approx(-math.radians(2.0) / 0.1) and wy == 0.0
    # past the limit: no rotation further out at all
    wx, wy, hit = view_limit(-2.0, 0.3, 0.0, [_bearing(74.0)], DOWN, HALF, 0.1)
    assert hit and (wx, wy) == (0.0, 0.0)


def test_a_rotation_that_brings_the_point_in_or_far_from_the_edge_is_untouched():
    assert view_limit(2.0, 0.0, 0.0, [_bearing(74.0)], DOWN, HALF, 0.1) == (2.0, 0.0, False)
    assert view_limit(-2.0, 1.0, 0.0, [_bearing(20.0)], DOWN, HALF, 0.1) == (-2.0, 1.0, False)


def test_the_law_direction_is_kept_and_the_strictest_point_wins():
    pts = [_bearing(60.0), _bearing(71.0)]
    wx, wy, hit = view_limit(-1.0, -1.0, 0.0, pts, DOWN, HALF, 0.1)
    assert hit and wx == pytest.approx(wy)          # scaled, not turned into another rotation
    assert wx == pytest.approx(-math.radians(1.0) / 0.1)


def test_the_controller_applies_it_at_an_edge_start():
    # the law's first command with the whole offset (no engagement blend, which would start
    # from delta1 = 0 and so from no rotation at all)
    cfg = load_config(autopilot="ardupilot").replace(control={"engage_blend_s": 0.0})
    ctl = Controller(cfg, 0.39)
    # level at 0.62 m, the target centre 1.25 m to the west: its far corners near 71 deg
    pos = (-0.04, 1.25, -0.62)
    bearings = []
    for p in cfg.target.points_m:
        d = (p[0] - pos[0], p[1] - pos[1], p[2] - pos[2])
        n = math.sqrt(sum(x * x for x in d))
        bearings.append(tuple(x / n for x in d))
    obs = Observation(t_s=10.0, t_host_s=10.0, pos_ned_m=pos, vel_ned_m_s=(0.0, 0.0, 0.0), q_wxyz=(1.0, 0.0, 0.0, 0.0),
                      rate_frd_rad_s=(0.0, 0.0, 0.0), bearings_frd=tuple(bearings))
    ctl.reset(obs)
    cmd, status = ctl.step(obs)
    assert status.saturation & SAT_VIEW
    wx, wy, wz = cmd.rate_frd_rad_s
    for b in bearings:  # no point turns towards the edge faster than the room left allows
        theta = math.acos(b[2])
        n = (b[1] / math.sin(theta), -b[0] / math.sin(theta))   # (b x down) / |b x down|
        room = math.radians(75.0 - VIEW_MARGIN_DEG) - theta
        assert wx * n[0] + wy * n[1] <= max(0.0, room) / cfg.limits.view_time_s + 1e-9
    # without the limit the law rolls left at the rate limit, turning the camera away from it
    free, _ = Controller(cfg.replace(camera={"fov_deg": 360.0}), 0.39).step(obs)
    assert free.rate_frd_rad_s[0] < -1.0 and wx > free.rate_frd_rad_s[0]
