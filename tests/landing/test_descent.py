"""The descent profile, the feature scaling along it and the gain check at every height
(offboard/runtime/descent.py), against closed forms and finite differences."""

import math

import pytest

from offboard.config import load_config
from offboard.control.controller import Controller
from offboard.control.gains import check_gains
from offboard.runtime.descent import FeatureScaling, Profile, ProfileParams, check_profile, descent_speed
from offboard.runtime.landing import profile_params

pytestmark = pytest.mark.unit

P = ProfileParams(start_height_m=2.0, gain_1_s=0.5, min_speed_m_s=0.2, max_speed_m_s=0.5, ramp_s=1.0,
                  end_height_m=-0.5, rest_height_m=0.0)


@pytest.mark.parametrize("h", [3.0, 1.2, 0.9, 0.6, 0.3, 0.1, -0.2])
def test_speed_is_the_clamped_proportional_law_away_from_its_corners(h):
    # the corners are rounded over the clamp's own argument: away from them the closed form holds
    # (k h = 0.45 .. 0.3 lies inside the rounding; 1.2 and above is v_max, 0.1 and below v_min)
    closed = min(max(P.gain_1_s * h, P.min_speed_m_s), P.max_speed_m_s)
    v = descent_speed(P, h)
    assert P.min_speed_m_s <= v <= P.max_speed_m_s
    if h >= 1.0 or h <= 0.4:
        assert v == pytest.approx(closed, abs=1e-12)


def test_speed_is_smooth_and_slows_towards_the_ground():
    hs = [2.0 - 0.001 * i for i in range(2500)]
    vs = [descent_speed(P, h) for h in hs]
    assert all(b <= a + 1e-15 for a, b in zip(vs, vs[1:]))           # slower as it descends
    slopes = [(b - a) / -0.001 for a, b in zip(vs, vs[1:])]
    assert max(abs(b - a) for a, b in zip(slopes, slopes[1:])) < 0.01  # no kink: the slope is continuous


def test_profile_descends_from_the_start_to_the_end_and_stays_there():
    prof = Profile(P)
    hs, t = [prof.height_m], 0.0
    while not prof.finished and t < 60.0:
        hs.append(prof.advance(0.01))
        t += 0.01
    assert prof.finished and hs[-1] == P.end_height_m
    assert all(b <= a for a, b in zip(hs, hs[1:]))
    # the ramp: the first 0.1 s move it by much less than v_max * 0.1 s
    assert hs[0] - hs[10] < 0.01 * P.max_speed_m_s
    # time to descend, against the integral of dh / v(h) (the ramp adds less than ramp_s)
    integral = sum(0.001 / descent_speed(P, 2.0 - 0.001 * (i + 0.5)) for i in range(2500))
    assert integral < t < integral + P.ramp_s
    assert prof.advance(1.0) == P.end_height_m and prof.advance(float("nan")) == P.end_height_m


def test_climbing_back_stops_at_the_start_height():
    prof = Profile(P)
    for _ in range(300):
        prof.advance(0.01)
    low = prof.height_m
    prof.restart_ramp(-1)
    for _ in range(3000):
        prof.advance(0.01)
    assert low < 1.5 and prof.height_m == P.start_height_m and prof.speed_m_s() < 0


def _centroid_jacobian_diag(fs: FeatureScaling, h: float, eps: float = 1e-6):
    """-d s*/d xi (NED diagonal) by central differences: what Q is, independently of its formula."""
    out = []
    for axis in range(3):
        def s_at(d):
            pose = list(fs.pose(h))
            pose[axis] += d
            g = FeatureScaling(fs.points, fs.weights, tuple(pose), fs.base)
            return g.goal_centroid(-pose[2])[axis]
        out.append(-(s_at(eps) - s_at(-eps)) / (2 * eps))
    return out


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot", None])
def test_scaling_keeps_the_laws_nominal_gain_along_the_profile(autopilot):
    cfg = load_config(autopilot=autopilot)
    base = (1.0, 1.0, cfg.gains.depth_gain) if cfg.gains.feature == "conditioned" else (1.0, 1.0, 1.0)
    fs = FeatureScaling(cfg.target.points_m, cfg.weights, cfg.desired.position_m, base)
    assert fs.cond(2.0) == pytest.approx(base, rel=1e-12)
    # s* at the start is the controller's own goal centroid
    assert fs.goal_centroid(2.0) == pytest.approx(Controller(cfg).sstar_ned, abs=1e-12)
    q0 = _centroid_jacobian_diag(fs, 2.0)
    for h in (1.5, 1.0, 0.6, 0.3, 0.1):
        q = _centroid_jacobian_diag(fs, h)
        a = fs.cond(h)
        # what the law sees, A(h) dS/dxi, is what it saw at the servo's height
        assert [ai * qi for ai, qi in zip(a, q)] == pytest.approx([b * x for b, x in zip(base, q0)], rel=1e-5)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_presets_pass_the_gain_check_at_every_height_of_the_profile(autopilot):
    cfg = load_config(autopilot=autopilot)
    reports = check_profile(cfg.gain_check_params(), profile_params(cfg))
    assert len(reports) >= 10 and reports[0][0] == 2.0 and reports[-1][0] < 0.1
    assert all(rep.ok for _h, rep in reports), [(h, rep.failures()) for h, rep in reports if not rep.ok]
    # at the servo's own height the check is check-gains' own
    assert reports[0][1].qform_min_eig == pytest.approx(check_gains(cfg).qform_min_eig, rel=1e-9)


def test_unscaled_gains_would_fail_near_the_ground():
    # the reason for the scaling: the preset's law with Q(h) as it is fails the check low down
    import dataclasses

    cfg = load_config(autopilot="px4")
    g = cfg.gain_check_params()
    t = dataclasses.replace(g.target, desired_pos_ned_m=(0.0, 0.0, -0.5), fov_deg=360.0)
    r_far = math.dist((0.0, 0.0, -0.5), cfg.target.points_m[0])
    low = dataclasses.replace(g, target=t, depth_min_m=0.9 * r_far, depth_max_m=1.18 * r_far)
    assert not check_gains(low).ok


@pytest.mark.parametrize("fov", [150.0, 90.0])
def test_view_floor_is_where_the_simulated_camera_loses_a_point(fov):
    from sitl.camera import SimCamera

    cfg = load_config(autopilot="px4")
    fs = FeatureScaling(cfg.target.points_m, cfg.weights, cfg.desired.position_m, (1.0, 1.0, 1.0))
    floor = fs.view_floor_m(fov)
    cam = SimCamera(cfg.target.points_m, (0.0, 0.0, 0.0), fov, 0.0, seed=0)
    level = (1.0, 0.0, 0.0, 0.0)
    assert cam.observe((0.0, 0.0, -floor * 1.001), level) is not None
    assert cam.observe((0.0, 0.0, -floor * 0.999), level) is None
    assert fs.view_floor_m(200.0) == 0.0
