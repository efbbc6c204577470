"""A nested pad on rendered images: the small marker inside the big one is detected down to
0.2 m, and a descent switches the law's feature from the big marker to the small one without a
jump in delta1, the rates or the thrust (1 px corner noise, 100 ms latency)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from offboard.config import load_config
from offboard.frames import euler_to_quat
from offboard.vision.camera import default_camera
from offboard.vision.detect import TargetLocator
from offboard.vision.render import RenderOptions, target_points_ned, target_renderer
from offboard.vision.settings import target_from_config

sys.path.insert(0, str(Path(__file__).parent))
from nested_flight import fly_nested  # noqa: E402

NESTED = {"nested_size_m": 0.12}


@pytest.mark.unit
@pytest.mark.parametrize("height_m", [2.0, 1.2, 0.8, 0.5, 0.3, 0.2])
def test_the_nested_marker_is_seen_down_to_0_2_m_and_says_which_markers_are_whole(height_m):
    """Rendered (noise, blur) over the pad with a small tilt: the nested corners' bearings agree
    with the truth within a pixel, or half a ground texel where the renderer's 5 mm texel is
    larger in the image; the big markers are whole in the image high up and gone low down
    (their centres then predicted through the pad plane), the nested one is whole at every
    height."""
    cfg = load_config().replace(target=NESTED)
    cam, target = default_camera(), target_from_config(cfg)
    q = euler_to_quat(math.radians(2.0), math.radians(-1.5), math.radians(10.0))
    pos = (0.02, -0.01, -height_m)
    r = target_renderer(cam, target, options=RenderOptions(noise_gray=4.0, blur_px=0.6))
    view = TargetLocator(cam, target).locate(r.render(pos, q))
    assert view.bearings_frd is not None, view.reason
    assert 4 in view.in_view
    big_whole = [m for m in view.in_view if m < 4]
    if height_m >= 1.2:
        assert big_whole == [0, 1, 2, 3]
    if height_m <= 0.5:
        assert big_whole == []
    truth = r.true_bearings(target_points_ned(target), pos, q)
    f_px = float(cam.camera_matrix[0, 0])
    err_px = [math.acos(min(1.0, float(a @ b))) * f_px for a, b in zip(view.bearings_frd, truth)]
    texel_px = r.texture.res_m / height_m * f_px
    assert max(err_px[4:]) < max(1.0, 0.5 * texel_px)
    # predicted from the small marker: its corner errors grow with the lever to the big centres
    lever = 0.5 * math.sqrt(2.0) / (0.5 * 0.12 * math.sqrt(2.0))
    assert max(err_px[:4]) < max(1.0, 0.5 * texel_px) * (1.0 if len(big_whole) == 4 else lever)


@pytest.mark.lockstep
def test_a_descent_switches_to_the_nested_marker_without_a_jump():
    """Held at 2 m, 1 m and 0.6 m over the pad (px4 flavour, rendered images, 1 px corner
    noise, 100 ms latency): the blend runs once from the big marker to the small one, while
    every big marker is still whole in the image; across it the per-tick steps of delta1, the
    rates and the thrust stay within the steps the descent shows without a switch; the servo
    then holds over the pad on the small marker (within 5 cm horizontally, by truth)."""
    cfg = load_config(autopilot="px4").replace(target=NESTED)
    tr = fly_nested(cfg, "px4", (2.0, 1.0, 0.6), hold_s=5.0, rate_m_s=0.15, start=(0.2, -0.15, -2.2))
    assert tr.outcome != "crashed"
    s = np.array(tr.sigma)
    t = np.array(tr.t_s)
    assert s[0] == 0.0 and s[-1] == 1.0
    k0 = int(np.argmax(s > 0.0))
    k1 = int(np.argmax(s >= 1.0))
    assert np.all(s[k0:] > 0.0), "the blend went back to the big marker"
    assert 0.8 < t[k1] - t[k0] < 1.3                              # switch_blend_s = 1
    assert all(set(v) >= {0, 1, 2, 3, 4} for v in tr.in_view[k0:k1 + 1])   # before a corner left

    d1 = np.array(tr.delta1)
    rates = np.array(tr.rates)
    thrust = np.array(tr.thrust)
    # a quiet stretch of the same descent before the switch: what noise alone does per tick
    before = (t > t[k0] - 4.0) & (t < t[k0] - 0.5)
    across = np.zeros_like(before)
    across[max(0, k0 - 20):k1 + 20] = True

    def step(x, mask):
        d = np.abs(np.diff(x, axis=0))
        d = d.max(axis=1) if d.ndim > 1 else d
        return float(d[mask[1:]].max())

    for name, x in (("delta1", d1), ("rates", rates), ("thrust", thrust)):
        assert step(x, across) <= 2.0 * step(x, before) + 1e-3, name
    # what a hard switch would have done to delta1 at the first blended tick: the blend's
    # whole move, taken in one step
    assert step(d1, across) < 0.25 * float(np.linalg.norm(d1[k1] - d1[k0])) + 0.02

    low = t > t[-1] - 2.0
    assert all(4 in v for v, m in zip(tr.in_view, low) if m)
    assert not any(u for u, m in zip(tr.no_usable_view, low) if m)
    assert max(e for e, m in zip(tr.horizontal_error_m, low) if m) < 0.05
