"""The image pipeline's parts against independent references: undistortion of many markers'
corners at once against OpenCV's own projection, the camera position from bearings of a known
pose, the all-sky frame, the ground texture's range, the shared noise bank's statistics and
determinism, the shared undistortion grid against OpenCV's projection, and the points
camera's bearings in closed form."""

import math

import cv2
import numpy as np
import pytest

from offboard.errors import ConfigError
from offboard.frames import euler_to_quat, quat_to_rot
from offboard.vision.camera import CameraModel, default_camera
from offboard.vision.detect import MarkerTarget, TargetLocator
from offboard.vision.render import RenderOptions, ground_texture, target_renderer
from offboard.vision.teach import solve_centre, solve_position

pytestmark = pytest.mark.unit

CAMERAS = {
    "ideal": default_camera(),
    "barrel": CameraModel(640, 480, ((300.0, 0, 318.0), (0, 301.0, 243.0), (0, 0, 1.0)), (-0.25, 0.07, 0.001, -0.0005, -0.008)),
    "fisheye": CameraModel(640, 480, ((260.0, 0, 321.0), (0, 260.0, 239.0), (0, 0, 1.0)), (0.03, -0.01, 0.002, -0.0005), "fisheye"),
}


def _project(cam: CameraModel, xy: np.ndarray) -> np.ndarray:
    """Normalised image points (Nx2) -> distorted pixels (Nx2), by OpenCV's projection."""
    pts = np.concatenate([xy, np.ones((len(xy), 1))], axis=1).reshape(-1, 1, 3)
    K, D, z = np.asarray(cam.K, float), np.asarray(cam.dist, float), np.zeros(3)
    if cam.model == "fisheye":
        px, _ = cv2.fisheye.projectPoints(pts, z, z, K, D)
    else:
        px, _ = cv2.projectPoints(pts, z, z, K, D)
    return px.reshape(-1, 2)


@pytest.mark.parametrize("name", CAMERAS)
def test_every_markers_corners_undistort_to_the_points_that_were_projected(name):
    cam = CAMERAS[name]
    loc = TargetLocator(cam, MarkerTarget())
    rng = np.random.default_rng(11)
    for _ in range(20):
        seen = sorted(int(m) for m in rng.choice(6, rng.integers(1, 6), replace=False))
        truth = {m: rng.uniform(-0.6, 0.6, (4, 2)) for m in seen}
        markers = {m: _project(cam, xy) for m, xy in truth.items()}
        markers[seen[0]] = markers[seen[0]].reshape(1, 4, 2).astype(np.float32)   # OpenCV's own layout
        got = loc._normalized(markers, seen)
        assert sorted(got) == seen
        for m in seen:
            tol = 1e-4 if m == seen[0] else 1e-8   # float32 pixels: ~1e-5 px
            assert got[m].shape == (4, 2) and np.abs(got[m] - truth[m]).max() < tol, (m, got[m], truth[m])


SQUARE = ((0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0))


def test_the_camera_position_from_the_bearings_of_a_known_pose():
    rng = np.random.default_rng(3)
    pts = np.asarray(SQUARE)
    for _ in range(20):
        c = rng.uniform(-2, 2, 3) - (0, 0, 3)
        b = pts - c
        b /= np.linalg.norm(b, axis=1, keepdims=True)
        assert np.abs(solve_centre(pts, b) - c).max() < 1e-9
        got, res = solve_position(SQUARE, b)
        assert np.abs(got - c).max() < 1e-9 and res < 1e-9
        noisy = b + rng.normal(0, 1e-3, b.shape)
        noisy /= np.linalg.norm(noisy, axis=1, keepdims=True)
        got, res = solve_position(SQUARE, noisy)
        assert np.abs(got - c).max() < 0.05 and 1e-4 < res < 1e-2   # the residual sees the noise


def test_the_camera_position_refuses_too_few_or_parallel_bearings():
    with pytest.raises(ConfigError):
        solve_centre(SQUARE[:1], np.array([[0.0, 0.0, 1.0]]))
    with pytest.raises(ConfigError):
        solve_centre(SQUARE, np.tile([0.0, 0.0, 1.0], (4, 1)))


@pytest.mark.parametrize("name", ["ideal", "barrel"])
def test_a_camera_at_or_below_the_ground_sees_only_sky(name):
    big = CAMERAS[name]
    cam = CameraModel(160, 120, np.asarray(big.K) * ((0.25,), (0.25,), (1.0,)), big.dist, big.model)
    r = target_renderer(cam, MarkerTarget())
    for pos, q in [((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)), ((1.5, -1.0, 0.5), euler_to_quat(0.02, -0.01, 1.0)),
                   ((0.0, 0.0, 1e-12), euler_to_quat(math.pi, 0, 0))]:
        img = r.render(pos, q)
        assert img.shape == (120, 160) and img.dtype == np.uint8 and np.all(img == r.sky_gray)
    assert not np.all(r.render((0.0, 0.0, -2.0), (1.0, 0.0, 0.0, 0.0)) == r.sky_gray)   # above it: the pad


@pytest.mark.parametrize("lo,hi,seed", [(70, 150, 0), (0, 255, 7), (100, 101, 1)])
def test_the_ground_texture_spans_its_gray_range(lo, hi, seed):
    t = ground_texture.__wrapped__(0.5, 0.005, seed, lo, hi)   # not through the cache
    assert t.shape == (200, 200) and t.dtype == np.uint8 and not t.flags.writeable
    assert int(t.min()) == lo and hi - 1 <= int(t.max()) <= hi
    assert np.array_equal(t, ground_texture.__wrapped__(0.5, 0.005, seed, lo, hi))
    if hi - lo > 1:
        assert not np.array_equal(t, ground_texture.__wrapped__(0.5, 0.005, seed + 1, lo, hi))


def test_sensor_noise_has_its_sigma_and_a_seed_gives_the_same_frames():
    from offboard.vision import render

    cam = CameraModel.from_fov(96, 64, 90.0)
    frames = [np.full((64, 96), g, np.uint8) for g in (100, 128, 90, 140)]

    def noisy(sigma, seed, clear=False):
        if clear:
            render._noise_bank.cache_clear()
        r = target_renderer(cam, MarkerTarget(), options=RenderOptions(noise_gray=sigma, seed=seed))
        return [r._add_noise(f) for f in frames], r._rng.random()
    first, after = noisy(4.0, 1, clear=True)
    for f, img in zip(frames, first):
        d = img.astype(float) - f
        assert abs(d.mean()) < 0.2 and 3.6 < d.std() < 4.4
    assert not np.array_equal(first[0] - frames[0], first[2] - frames[2])   # a new field each frame
    again, again_after = noisy(4.0, 1)                                     # the bank from the cache
    assert all(np.array_equal(a, b) for a, b in zip(first, again)) and again_after == after
    other, _ = noisy(4.0, 2)
    assert not np.array_equal(first[0], other[0])
    half, _ = noisy(2.0, 1)
    assert 1.7 < (half[0].astype(float) - frames[0]).std() < 2.3


@pytest.mark.parametrize("name", CAMERAS)
def test_the_undistortion_grid_is_each_pixels_normalised_point(name):
    """Every grid entry projected back by OpenCV lands on its own pixel, for the lens under
    any mount (renderers of one lens share the grid). The outer fifth of the frame is left
    out: there a strong barrel's iterative undistortion has not converged to the inverse."""
    big = CAMERAS[name]
    K = tuple(map(tuple, (np.asarray(big.K) * ((0.25,), (0.25,), (1.0,))).tolist()))
    lens = CameraModel(160, 120, K, big.dist, big.model)
    v, u = np.mgrid[12:108:7, 16:144:9]
    for cam in (lens, lens.with_mount((0.0, 0.0, 90.0)), lens.with_mount((3.0, -2.0, 0.0))):
        x, y = target_renderer(cam, MarkerTarget())._pixel_grid()
        assert x.dtype == np.float32 and x.shape == (120, 160)
        xy = np.stack([x[v, u].ravel(), y[v, u].ravel()], axis=1).astype(np.float64)
        px = _project(lens, xy)
        assert np.abs(px - np.stack([u.ravel(), v.ravel()], axis=1)).max() < 1e-3


@pytest.mark.parametrize("noise", [0.0, 0.003])
def test_the_points_camera_sees_the_true_bearings(noise):
    from sitl.camera import SimCamera

    cam = SimCamera(SQUARE, (2.0, -3.0, 10.0), fov_deg=100.0, noise_rad=noise, seed=4)
    rng = np.random.default_rng(5)
    errs, seen = [], 0
    for _ in range(500):
        pos = rng.uniform((-1, -1, -4), (1, 1, -1.5))
        q = euler_to_quat(*rng.uniform(-0.3, 0.3, 3).tolist())
        R = np.array(quat_to_rot(q)).reshape(3, 3)
        truth = (np.asarray(SQUARE) - pos) @ R          # rows: R^T (P - pos)
        truth /= np.linalg.norm(truth, axis=1, keepdims=True)
        axis = np.array(cam.axis_frd)
        in_view = bool(np.all(truth @ axis >= math.cos(math.radians(50.0))))
        got = cam.observe(tuple(pos.tolist()), q)
        assert (got is not None) == in_view
        if got is not None:
            seen += 1
            g = np.asarray(got)
            assert np.allclose(np.linalg.norm(g, axis=1), 1.0)
            errs += np.arccos(np.clip((g * truth).sum(axis=1), -1, 1)).tolist()
    assert seen > 100
    if noise == 0.0:
        assert max(errs) < 1e-7
    else:   # three N(0, sigma) components, the radial one lost to the normalisation: ~sigma sqrt(2)
        assert 0.8 * noise * math.sqrt(2) < math.sqrt(np.mean(np.square(errs))) < 1.2 * noise * math.sqrt(2)
    assert cam.observe(SQUARE[0], (1.0, 0.0, 0.0, 0.0)) is None   # on a target point
