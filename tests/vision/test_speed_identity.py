"""The image pipeline's hand-optimised spots give the same floats and pixels as the
straightforward code they replaced (kept here as the reference): the displacement since
capture, the batched undistortion, the all-sky frame, the in-place ground texture."""

import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from offboard.frames import euler_to_quat
from offboard.vision.camera import CameraModel, default_camera
from offboard.vision.detect import MarkerTarget, TargetLocator
from offboard.vision.pipeline import AttitudeHistory
from offboard.vision.render import RenderOptions, ground_texture, target_renderer
from offboard.vision.teach import solve_centre, solve_position

pytestmark = pytest.mark.unit

CAMERAS = {
    "ideal": default_camera(),
    "barrel": CameraModel(640, 480, ((300.0, 0, 318.0), (0, 301.0, 243.0), (0, 0, 1.0)), (-0.25, 0.07, 0.001, -0.0005, -0.008)),
    "fisheye": CameraModel(640, 480, ((260.0, 0, 321.0), (0, 260.0, 239.0), (0, 0, 1.0)), (0.03, -0.01, 0.002, -0.0005), "fisheye"),
}


def _displacement_reference(buf, t0_s, t1_s):
    """AttitudeHistory.displacement as it was: a numpy sum over every sample."""
    d = np.zeros(3)
    if not buf or t1_s <= t0_s:
        return d
    for k, (t, _, v) in enumerate(buf):
        t_next = buf[k + 1][0] if k + 1 < len(buf) else t1_s
        a, b = max(t, t0_s), min(t_next, t1_s)
        if k == 0 and t0_s < t:
            a = t0_s
        if b > a:
            if v is None:
                return None
            d += (b - a) * np.asarray(v)
    return d


finite = st.floats(-20.0, 20.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(steps=st.lists(st.tuples(st.floats(1e-4, 0.05), st.one_of(st.none(), st.tuples(finite, finite, finite)),
                                st.booleans()), min_size=0, max_size=60),
       t0=st.floats(-0.5, 3.0), span=st.floats(-0.1, 1.5))
def test_displacement_fast_path_is_the_numpy_sum(steps, t0, span):
    h = AttitudeHistory(span_s=1.0)
    t = 0.0
    for dt, v, host in steps:
        t += dt
        h.add(SimpleNamespace(t_s=t, q_wxyz=(1.0, 0.0, 0.0, 0.0), vel_ned_m_s=v, t_host_s=t + 0.01 if host else None))
    t1 = t0 + span
    want = _displacement_reference(h._buf, t0, t1)
    got = h.displacement_ned(t0, t1)
    assert h._plain
    if want is None:
        assert got is None and h.displacement(t0, t1) is None
    else:
        assert got == tuple(want.tolist())
        assert h.displacement(t0, t1).tolist() == want.tolist()


def test_displacement_of_non_float_velocities_takes_the_numpy_sum():
    h = AttitudeHistory()
    for k in range(5):
        h.add(SimpleNamespace(t_s=0.1 * k, q_wxyz=(1.0, 0.0, 0.0, 0.0), vel_ned_m_s=np.float32([0.3, -0.1 * k, 0.7])))
    assert not h._plain
    assert h.displacement(0.05, 0.5).tolist() == _displacement_reference(h._buf, 0.05, 0.5).tolist()


@pytest.mark.parametrize("name", CAMERAS)
def test_batched_undistortion_is_per_marker_undistortion(name):
    """from_markers undistorts every seen marker's corners in one call: the same floats as one
    call per marker (OpenCV and the pinhole formula treat each point on its own)."""
    cam = CAMERAS[name]
    loc = TargetLocator(cam, MarkerTarget())
    rng = np.random.default_rng(11)
    for _ in range(50):
        markers = {m: rng.uniform((0, 0), (640, 480), (4, 2)) for m in rng.choice(6, rng.integers(1, 5), replace=False)}
        seen = sorted(markers)
        got = loc._normalized(markers, seen)
        for m in seen:
            assert got[m].tolist() == cam.normalized(markers[m]).tolist()


def _solve_position_reference(points_m, bearings_ned):
    """offboard.vision.teach.solve_position as it was, before solve_centre was split out of it
    (what the pipeline called per frame for the ranges)."""
    P = np.asarray(points_m, dtype=float).reshape(-1, 3)
    B = np.asarray(bearings_ned, dtype=float).reshape(-1, 3)
    A_sum = np.zeros((3, 3))
    rhs = np.zeros(3)
    for p, b in zip(P, B):
        A = np.eye(3) - np.outer(b, b)
        A_sum += A
        rhs += A @ p
    c = np.linalg.solve(A_sum, rhs)
    res = 0.0
    for p, b in zip(P, B):
        d = p - c
        res = max(res, math.atan2(float(np.linalg.norm(np.cross(d, b))), float(d @ b)))
    return c, res


def test_solve_centre_is_solve_positions_position():
    """solve_centre (the pipeline's per-frame ranges, on the target's points as an array) and
    solve_position give the position (and residual) of the code before the split."""
    rng = np.random.default_rng(3)
    pts = ((0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0))
    for _ in range(20):
        c = rng.uniform(-2, 2, 3) - (0, 0, 3)
        b = np.asarray(pts) - c + rng.normal(0, 0.01, (4, 3))
        b /= np.linalg.norm(b, axis=1, keepdims=True)
        want_c, want_res = _solve_position_reference(pts, b)
        assert solve_centre(np.asarray(pts), b).tolist() == want_c.tolist()
        got_c, got_res = solve_position(pts, b)
        assert got_c.tolist() == want_c.tolist() and got_res == want_res
        assert solve_centre(pts, b).tolist() == solve_position(pts, b)[0].tolist()


def _sampled_reference(r, pos, q):
    """Renderer.render's remap path as it was for a camera below the ground: every pixel."""
    H = r.texel_homography(pos, q).astype(np.float32)
    x, y = r._pixel_grid()
    wz = H[2, 0] * x + H[2, 1] * y + H[2, 2]
    up = np.ones_like(wz, bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / wz
        mx = (H[0, 0] * x + H[0, 1] * y + H[0, 2]) * inv
        my = (H[1, 0] * x + H[1, 1] * y + H[1, 2]) * inv
    mx[up] = -1e6
    my[up] = -1e6
    img = cv2.remap(r.texture.image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
    img[up] = r.sky_gray
    return img


@pytest.mark.parametrize("name", ["ideal", "barrel"])
def test_a_camera_on_or_below_the_ground_renders_the_sky_frame_it_always_did(name):
    big = CAMERAS[name]   # a quarter of the size: the same code, a sixteenth of the pixels
    cam = CameraModel(160, 120, np.asarray(big.K) * ((0.25,), (0.25,), (1.0,)), big.dist, big.model)
    r = target_renderer(cam, MarkerTarget(), options=RenderOptions(blur_px=0.6, exposure=1.2))
    for pos, q in [((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)), ((1.5, -1.0, 0.0), euler_to_quat(0.02, -0.01, 1.0)),
                   ((0.3, 0.2, 0.5), euler_to_quat(0.4, 0.1, -2.0)), ((0.0, 0.0, 1e-12), euler_to_quat(math.pi, 0, 0))]:
        assert r.render(pos, q).tobytes() == r._finish(_sampled_reference(r, pos, q), (0.0, 0.0, 0.0)).tobytes()


@pytest.mark.parametrize("args", [(1.0, 0.005, 0), (1.0, 0.005, 3), (0.5, 0.01, 7, 0, 255), (0.5, 0.005, 1, 100, 101)])
def test_ground_texture_in_place_is_the_formula(args):
    half, res, seed, *lohi = args
    lo, hi = lohi or (70, 150)
    n = int(round(2 * half / res))
    rng = np.random.default_rng(seed)
    coarse = cv2.resize(rng.random((64, 64), dtype=np.float32), (n, n), interpolation=cv2.INTER_CUBIC)
    mid = cv2.resize(rng.random((512, 512), dtype=np.float32), (n, n), interpolation=cv2.INTER_LINEAR)
    t = 0.65 * coarse + 0.35 * mid
    t = (t - t.min()) / max(1e-6, float(t.max() - t.min()))
    want = (lo + (hi - lo) * t).astype(np.uint8)
    got = ground_texture.__wrapped__(*args)   # not through the cache: it keeps the flights' textures
    assert got.dtype == want.dtype and got.tobytes() == want.tobytes()


def _observe_reference(cam, pos_ned_m, q_wxyz):
    """sitl.camera.SimCamera.observe as it was (attribute loads in the loop)."""
    from offboard.frames import quat_to_rot

    R = quat_to_rot(q_wxyz)
    ax, ay, az = cam.axis_frd
    out = []
    sigma = cam.noise_rad
    for P in cam.points_ned_m:
        dn, de, dd = P[0] - pos_ned_m[0], P[1] - pos_ned_m[1], P[2] - pos_ned_m[2]
        bx = R[0] * dn + R[3] * de + R[6] * dd
        by = R[1] * dn + R[4] * de + R[7] * dd
        bz = R[2] * dn + R[5] * de + R[8] * dd
        r = math.sqrt(bx * bx + by * by + bz * bz)
        if r < 1e-6:
            return None
        bx, by, bz = bx / r, by / r, bz / r
        if bx * ax + by * ay + bz * az < cam.cos_half_fov:
            return None
        if sigma > 0.0:
            g = cam._rng.gauss
            bx, by, bz = bx + sigma * g(0, 1), by + sigma * g(0, 1), bz + sigma * g(0, 1)
            n = math.sqrt(bx * bx + by * by + bz * bz)
            bx, by, bz = bx / n, by / n, bz / n
        out.append((bx, by, bz))
    return tuple(out)


@pytest.mark.parametrize("noise", [0.0, 0.003])
def test_points_camera_observe_is_the_reference(noise):
    """The same bearings and the same RNG stream (the next draw agrees too) on random poses,
    in view, partly out of view and on the target."""
    from sitl.camera import SimCamera

    pts = ((0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0))
    fast, ref = (SimCamera(pts, (2.0, -3.0, 10.0), fov_deg=100.0, noise_rad=noise, seed=4) for _ in range(2))
    rng = np.random.default_rng(5)
    for _ in range(2000):
        pos = tuple(rng.uniform((-3, -3, -4), (3, 3, 0.2)).tolist())
        q = euler_to_quat(*rng.uniform(-0.6, 0.6, 3).tolist())
        assert fast.observe(pos, q) == _observe_reference(ref, pos, q)
    assert fast.observe((0.5, 0.5, 0.0), (1.0, 0.0, 0.0, 0.0)) is None is _observe_reference(ref, (0.5, 0.5, 0.0), (1.0, 0.0, 0.0, 0.0))
    assert fast._rng.random() == ref._rng.random()


def _noise_reference(seed, sigma, frames, bank_n=6, pad=37):
    """Renderer._add_noise as it was: the bank drawn from a fresh generator, then per frame."""
    rng = np.random.default_rng(seed)
    out, bank = [], None
    for img in frames:
        h, w = img.shape
        if bank is None:
            bank = []
            for _ in range(bank_n):
                n = np.rint(rng.standard_normal((h + pad, w + pad), dtype=np.float32) * np.float32(sigma))
                bank.append((np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8)))
        pos, neg = bank[int(rng.integers(bank_n))]
        dy, dx = (int(v) for v in rng.integers(0, pad, 2))
        out.append(cv2.subtract(cv2.add(img, pos[dy:dy + h, dx:dx + w]), neg[dy:dy + h, dx:dx + w]).tobytes())
    return out


def test_the_shared_noise_bank_gives_the_noise_of_a_fresh_draw():
    """Renderers of the same seed share the bank drawn by the first: every frame's noise (and
    the generator's later draws) are those the renderer would have drawn itself."""
    from offboard.vision import render

    cam = CameraModel.from_fov(96, 64, 90.0)
    frames = [np.full((64, 96), g, np.uint8) for g in (0, 100, 250, 30, 128, 7, 200, 90)]
    render._noise_bank.cache_clear()
    for sigma, seed in [(4.0, 1), (4.0, 1), (2.5, 1), (4.0, 2), (4.0, 1)]:
        r = target_renderer(cam, MarkerTarget(), options=RenderOptions(noise_gray=sigma, seed=seed))
        assert [r._add_noise(f).tobytes() for f in frames] == _noise_reference(seed, sigma, frames)
        ref_rng = np.random.default_rng(seed)
        _noise_reference_rng(ref_rng, sigma, frames)
        assert r._rng.random() == ref_rng.random()
    assert render._noise_bank.cache_info().hits == 2


def _noise_reference_rng(rng, sigma, frames, bank_n=6, pad=37):
    """Advance rng by the draws of _noise_reference (the bank, then two per frame)."""
    h, w = frames[0].shape
    for _ in range(bank_n):
        rng.standard_normal((h + pad, w + pad), dtype=np.float32)
    for _ in frames:
        rng.integers(bank_n)
        rng.integers(0, pad, 2)


@pytest.mark.parametrize("name", CAMERAS)
def test_the_shared_pixel_grid_is_the_lens_own(name):
    """Renderers of one lens (any mount) share the undistortion grid: that of the camera itself."""
    from offboard.vision import render

    big = CAMERAS[name]
    K = tuple(map(tuple, (np.asarray(big.K) * ((0.25,), (0.25,), (1.0,))).tolist()))
    lens = CameraModel(160, 120, K, big.dist, big.model)
    own = render._pixel_grid(lens.with_mount((0.0, 0.0, 90.0)))
    render._lens_grid.cache_clear()
    for cam in (lens, lens.with_mount((0.0, 0.0, 90.0)), lens.with_mount((3.0, -2.0, 0.0))):
        got = target_renderer(cam, MarkerTarget())._pixel_grid()
        assert all(g.tobytes() == o.tobytes() and g.dtype == np.float32 for g, o in zip(got, own))
    assert render._lens_grid.cache_info().hits == 2
