"""The nested feature's blend (offboard/control/nested.py): delta1 along a blend is continuous
and its time derivative is the finite difference of the closed form; the matched inner
weights give the same lateral Q where the blend starts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.control.features import desired_bearings_ned, q_matrix
from offboard.control.nested import (NestedParams, NestedSwitch, matched_inner_weights, smoothstep5,
                                     switch_camera_position)

pytestmark = pytest.mark.unit

OUTER = ((0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0))
INNER = ((0.06, -0.06, 0.0), (0.06, 0.06, 0.0), (-0.06, 0.06, 0.0), (-0.06, -0.06, 0.0))


def _switch(blend_s=1.0):
    a_in = matched_inner_weights(OUTER, (1.0,) * 4, INNER, 30.0)
    p = NestedParams((0, 1, 2, 3), (4, 5, 6, 7), (1.0,) * 4, a_in, 30.0, blend_s)
    return NestedSwitch(p, OUTER + INNER, (0.0, 0.0, -1.0)), a_in


def _bearings(cam):
    return desired_bearings_ned(OUTER + INNER, cam)   # level, yaw 0: body = NED


def _delta1(sw, t, cam):
    b = _bearings(cam)
    w, s = sw.update(t, b)
    return np.array([sum(a * p[k] for a, p in zip(w, b)) - s[k] for k in range(3)])


def test_delta1_is_continuous_and_its_rate_is_the_closed_form():
    """A camera 10 cm off the goal, the outer points past the trigger: delta1(t) through the
    blend has no step, and its derivative (central difference) equals
    sigma'(t) (delta_inner - delta_outer) of the closed form."""
    cam = (0.1, -0.05, -0.7)   # the outer points 45 deg off the axis: past 30
    sw, _ = _switch()
    sw.update(0.0, _bearings((0.0, 0.0, -2.0)))       # engaged high up: the outer feature
    assert sw.sigma == 0.0
    dt = 1e-3
    ts = np.arange(dt, 1.2, dt)
    d = np.array([_delta1(sw, t, cam) for t in ts])
    steps = np.linalg.norm(np.diff(d, axis=0), axis=1)
    # the closed form: delta(sigma) = (1 - sigma) delta_outer + sigma delta_inner
    b = np.array(_bearings(cam))
    pbar = np.array(desired_bearings_ned(OUTER + INNER, (0.0, 0.0, -1.0)))
    a_out = np.array([1.0] * 4 + [0.0] * 4)
    a_in = np.array([0.0] * 4 + list(sw.p.alpha_inner))
    gap = a_in @ (b - pbar) - a_out @ (b - pbar)
    r = ts / 1.0   # the ramp runs from the last update before the trigger (t = 0)
    sig_dot = np.array([30.0 * x * x * (1.0 - x) ** 2 if 0.0 < x < 1.0 else 0.0 for x in r])
    fd = (d[2:] - d[:-2]) / (2 * dt)
    np.testing.assert_allclose(fd, sig_dot[1:-1, None] * gap[None, :], atol=2e-3 * np.linalg.norm(gap) + 1e-9)
    # no step larger than the largest rate times one tick
    assert steps.max() <= 1.9 * np.linalg.norm(gap) * dt + 1e-12
    assert sw.sigma == 1.0
    np.testing.assert_allclose(d[-1], a_in @ (b - pbar), atol=1e-12)


def test_the_blend_goes_back_up_only_past_the_release_angle():
    sw, _ = _switch(blend_s=0.0)
    sw.update(0.0, _bearings((0.0, 0.0, -0.7)))
    assert sw.sigma == 1.0
    # the outer points at 27 deg (h 1.39 m): inside the trigger, not inside the release (25 deg)
    sw.update(0.1, _bearings((0.0, 0.0, -1.39)))
    assert sw.sigma == 1.0
    sw.update(0.2, _bearings((0.0, 0.0, -1.6)))
    assert sw.sigma == 0.0


def test_matched_weights_give_the_outer_lateral_q_where_the_switch_starts():
    cam = switch_camera_position(OUTER, 30.0)
    outer_angle = max(math.degrees(math.acos(b[2])) for b in desired_bearings_ned(OUTER, cam))
    assert outer_angle == pytest.approx(30.0)
    a_in = matched_inner_weights(OUTER, (1.0,) * 4, INNER, 30.0)
    def lateral(points, w):
        b = desired_bearings_ned(points, cam)
        r = [math.dist(p, cam) for p in points]
        return np.trace(q_matrix(b, r, w)[:2, :2])
    assert lateral(INNER, a_in) == pytest.approx(lateral(OUTER, (1.0,) * 4), rel=1e-12)


def test_smoothstep_has_flat_ends():
    h = 1e-6
    for r in (0.0, 1.0):
        assert abs(smoothstep5(r + h) - smoothstep5(r - h)) / (2 * h) < 1e-6
