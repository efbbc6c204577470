"""The first second of servo (the feature's reading of the goal without the engagement blend,
and with it: DERIVATION.md section 9). PX4's standard start (1.8 m off, 1 m above the goal) climbs
~0.75 m first. Not the dynamic extension's initial state: at engagement u = m g, udot = 0 and
the rate setpoint is the measured rate, so at the goal the first command is the hover stream's
own. The climb is the spherical centroid feature's: a lateral offset spreads the bearings, which
shortens the centroid's down component as being closer to the target would, and the
conditioned feature weights that component by depth_gain (3), so the law reads the start as
below the goal and climbs until the lateral error has shrunk."""

import math

import pytest

from offboard.config import load_config
from offboard.control.controller import Controller
from offboard.types import Observation

pytestmark = pytest.mark.unit


def _obs(cfg, pos, t_s=10.0):
    bearings = []
    for p in cfg.target.points_m:
        d = (p[0] - pos[0], p[1] - pos[1], p[2] - pos[2])
        n = math.sqrt(sum(x * x for x in d))
        bearings.append(tuple(x / n for x in d))
    return Observation(t_s=t_s, t_host_s=t_s, pos_ned_m=pos, vel_ned_m_s=(0.0, 0.0, 0.0),
                       q_wxyz=(1.0, 0.0, 0.0, 0.0), rate_frd_rad_s=(0.0, 0.0, 0.0), bearings_frd=tuple(bearings))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_engaging_at_the_goal_sends_the_hover_stream_s_own_command(autopilot):
    cfg = load_config(autopilot=autopilot)
    hover = 0.47
    ctl = Controller(cfg, hover)
    obs = _obs(cfg, tuple(cfg.desired.position_m))
    ctl.reset(obs)
    assert ctl.state.u_n == pytest.approx(cfg.vehicle.mass_kg * 9.81, rel=1e-3) and ctl.state.udot_n_s == 0.0
    for k in range(1, 50):  # half a second at 100 Hz: nothing moves
        cmd, _ = ctl.step(_obs(cfg, tuple(cfg.desired.position_m), 10.0 + 0.01 * k))
        assert cmd.thrust_norm == pytest.approx(hover, abs=1e-6)
        assert max(map(abs, cmd.rate_frd_rad_s)) < 1e-6


def test_the_standard_start_reads_as_below_the_goal_so_the_law_climbs_first():
    # the feature's reading of the goal, so with the goal at once (no engagement blend)
    cfg = load_config(autopilot="px4").replace(control={"engage_blend_s": 0.0})
    ctl = Controller(cfg, 0.5)
    start = (1.5, -1.0, -3.0)                     # 1 m ABOVE the goal (0, 0, -2)
    obs = _obs(cfg, start)
    ctl.reset(obs)
    _, status = ctl.step(obs)
    assert status.delta1[2] < -1.0                # the feature's down error: "climb"
    # straight above the goal at the same height it reads "descend", as it should
    ctl2 = Controller(cfg, 0.5)
    above = _obs(cfg, (0.0, 0.0, -3.0))
    ctl2.reset(above)
    assert ctl2.step(above)[1].delta1[2] > 0.0
    # so the thrust rises from hover at once, by the law (u and udot started at m g and 0)
    cmd = None
    for k in range(1, 30):
        cmd, _ = ctl.step(_obs(cfg, start, 10.0 + 0.01 * k))
    assert cmd.thrust_norm > 0.5 + 0.05


def test_with_the_blend_the_first_step_from_far_away_is_the_hover_stream_s():
    """DERIVATION.md section 9: the reference starts at the measured centroid (delta1 = 0), so
    the still vehicle far from the goal gets hover and its own rates; the goal is reached by
    the reference at engage_blend_s."""
    cfg = load_config(autopilot="px4")
    T = cfg.control.engage_blend_s
    assert T > 0.0
    ctl = Controller(cfg, 0.5)
    start = (1.5, -1.0, -3.0)
    ctl.reset(_obs(cfg, start))
    cmd, status = ctl.step(_obs(cfg, start))
    assert max(map(abs, status.delta1)) < 1e-9
    assert cmd.thrust_norm == pytest.approx(0.5, abs=1e-6) and max(map(abs, cmd.rate_frd_rad_s)) < 1e-6
    # after the blend delta1 is the goal's, as without it
    plain = Controller(cfg.replace(control={"engage_blend_s": 0.0}), 0.5)
    plain.reset(_obs(cfg, start))
    want = plain.step(_obs(cfg, start, 10.0 + T))[1].delta1
    got = ctl.step(_obs(cfg, start, 10.0 + T))[1].delta1
    assert got == pytest.approx(want, abs=1e-12)
