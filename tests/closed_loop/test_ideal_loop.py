"""Closed loops on the ideal vehicle (sitl/ideal.py), no MAVLink."""

import itertools
import math

import pytest

from offboard.config import load_config
from offboard.control.gains import check_gains
from sitl.harness.ideal import IdealLoop, start_attitude

pytestmark = pytest.mark.lockstep

CFG = load_config()
GOAL = CFG.desired.position_m


def _grid():
    """30 starts: lateral 0..2 m in any direction, height error -1.5/0/+1.5 m, tilt 0 or 20
    deg, yaw spread over the circle; the two that start at the goal are dropped."""
    starts = []
    for i, (lat, dh) in enumerate(itertools.product([0.0, 0.5, 1.0, 1.5, 2.0], [-1.5, 0.0, 1.5])):
        for j, tilt in enumerate([0.0, 20.0]):
            ang = math.radians((i * 40 + j * 77) % 360)
            pos = (GOAL[0] + lat * math.cos(ang), GOAL[1] + lat * math.sin(ang), GOAL[2] + dh)
            yaw = (i * 97 + j * 53) % 360 - 180
            if math.dist(pos, GOAL) > 0.05:
                starts.append((pos, tilt, yaw))
    return starts


GRID = _grid()


def test_grid_is_large_enough():
    assert len(GRID) >= 20


@pytest.mark.parametrize("pos, tilt, yaw", GRID, ids=[f"{p[0]:+.1f},{p[1]:+.1f},{p[2]:+.1f}/t{t:.0f}/y{y}" for p, t, y in GRID])
def test_torque_level_lyapunov_decreases_and_converges(pos, tilt, yaw):
    assert check_gains(CFG).theorem1_ok  # the default gains are Theorem-1 gains
    loop = IdealLoop(CFG, model="torque", start_pos_ned_m=pos, start_q_wxyz=start_attitude(tilt, yaw, yaw + 30),
                     control_hz=500, physics_hz=500, camera_fov_deg=360)
    tr = loop.run(60.0, stop_when_error_below_m=0.01)
    assert tr.pos_err_m[-1] < 0.01, f"error {tr.pos_err_m[-1]:.3f} m after {tr.t_s[-1]:.1f} s"
    assert tr.t_s[-1] < 60.0
    worst = max((b - a) / a for a, b in zip(tr.L, tr.L[1:]))
    assert worst < 0.0, f"L increased by {worst:.2e} (relative) on some step"


def test_rate_loop_50ms_at_50hz_converges_from_1_8m():
    loop = IdealLoop(CFG, model="rate", rate_tau_s=0.05, control_hz=50, start_pos_ned_m=(1.5, -1.0, -3.0))
    assert math.dist((1.5, -1.0), GOAL[:2]) == pytest.approx(1.8, abs=0.01)
    tr = loop.run(45.0)
    assert tr.pos_err_m[-1] < 0.05
    assert max(tr.tilt_deg) < 35.0
    assert tr.lost_target < 10  # a few samples at the start, while it tilts hardest


def test_too_fast_gains_diverge_through_the_rate_loop_as_the_checker_predicts():
    # the whole offset at once (no engagement blend): the blend starts these gains in the small
    # and they then converge in this ideal loop, the checker's rule being sufficient, not necessary
    cfg = CFG.replace(gains={"k1": 2.0, "k2": 4.0, "k3": 30.0, "k4": 30.0},
                      control={"rate_hz": 50.0, "engage_blend_s": 0.0})
    assert not check_gains(cfg).timescale_ok
    tr = IdealLoop(cfg, model="rate", rate_tau_s=0.05, control_hz=50, start_pos_ned_m=(1.5, -1.0, -3.0)).run(30.0)
    assert not (tr.pos_err_m[-1] < 0.05 and max(tr.tilt_deg) < 35.0)
