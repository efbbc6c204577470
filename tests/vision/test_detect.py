"""Bearings from images match the true bearings within one pixel's angle: on our renderer's
frames and on frames made by other code (a warped top view of the pad, a lens distortion
applied with OpenCV's own maps, noise); wrong ids, partial views and bad frames."""

import cv2
import numpy as np
import pytest

from offboard.frames import euler_to_quat, quat_to_rot
from offboard.vision.camera import CameraModel, default_camera
from offboard.vision.detect import MarkerTarget, TargetLocator, angle_between, detect_markers, make_detector
from offboard.vision.render import RenderOptions, target_points_ned, target_renderer

pytestmark = pytest.mark.unit

TARGET = MarkerTarget()
K = ((320.0, 0.0, 320.0), (0.0, 320.0, 240.0), (0.0, 0.0, 1.0))
CAMERAS = {
    "ideal": default_camera(),
    "barrel": CameraModel(640, 480, ((300.0, 0, 318.0), (0, 301.0, 243.0), (0, 0, 1.0)), (-0.25, 0.07, 0.001, -0.0005, -0.008)),
    "fisheye": CameraModel(640, 480, ((260.0, 0, 321.0), (0, 260.0, 239.0), (0, 0, 1.0)), (0.03, -0.01, 0.002, -0.0005), "fisheye"),
}
rng = np.random.default_rng(7)
POSES = [((rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), -rng.uniform(1.6, 3.2)),
          euler_to_quat(rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15), rng.uniform(-3, 3))) for _ in range(6)]


def _errors_px(cam, bearings, truth):
    return [angle_between(a, b) / cam.pixel_angle_rad for a, b in zip(bearings, truth)]


@pytest.mark.parametrize("name", CAMERAS)
def test_rendered_frames_give_the_true_bearings_within_a_pixel(name):
    cam = CAMERAS[name]
    r = target_renderer(cam, TARGET, options=RenderOptions(noise_gray=4.0, blur_px=0.6, seed=3))
    loc = TargetLocator(cam, TARGET)
    worst = 0.0
    for pos, q in POSES:
        view = loc.locate(r.render(pos, q))
        assert view.bearings_frd is not None, view.reason
        assert all(view.measured)
        worst = max(worst, *_errors_px(cam, view.bearings_frd, r.true_bearings(target_points_ned(TARGET), pos, q)))
    assert worst < 1.0


def _pad_canvas(res_m=0.004, half_m=0.8, ids=(0, 1, 2, 3), centres=((0.5, 0.5), (0.5, -0.5), (-0.5, -0.5), (-0.5, 0.5)), size_m=0.3):
    """A top view of the pad drawn independently of offboard.vision.render: white, markers top = north."""
    n = int(round(2 * half_m / res_m))
    canvas = np.full((n, n), 255, np.uint8)
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    side = int(round(size_m / res_m))
    for mid, (cn, ce) in zip(ids, centres):
        col0 = int(round((ce - size_m / 2 + half_m) / res_m))
        row0 = int(round((half_m - (cn + size_m / 2)) / res_m))
        canvas[row0:row0 + side, col0:col0 + side] = cv2.aruco.generateImageMarker(d, mid, side)
    # canvas pixel (col, row) centre -> (N, E, 1)
    to_ne = np.array([[0.0, -res_m, half_m - 0.5 * res_m], [res_m, 0.0, -half_m + 0.5 * res_m], [0, 0, 1.0]])
    return canvas, to_ne


def _ideal_view(pos, q, Kmat, canvas, to_ne, size=(640, 480)):
    """warpPerspective of the pad canvas for a downward camera (zero mount) at pos, q."""
    R_nc = np.array(quat_to_rot(q)).reshape(3, 3)  # zero mount: camera = body
    C = np.asarray(pos)
    T = np.array([[1.0, 0, -C[0]], [0, 1.0, -C[1]], [0, 0, -C[2]]])
    H = np.asarray(Kmat) @ R_nc.T @ T @ to_ne
    return cv2.warpPerspective(canvas, H, size, flags=cv2.INTER_LINEAR, borderValue=110)


def _true(pos, q, pts):
    R = np.array(quat_to_rot(q)).reshape(3, 3)
    d = (np.asarray(pts) - np.asarray(pos)) @ R
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_warped_pad_from_other_code_within_a_pixel():
    canvas, to_ne = _pad_canvas()
    cam = default_camera()
    loc = TargetLocator(cam, TARGET)
    pts = np.asarray(TARGET.points_m)
    for pos, q in POSES:
        img = _ideal_view(pos, q, K, canvas, to_ne)
        img = np.clip(img + rng.normal(0, 3.0, img.shape), 0, 255).astype(np.uint8)
        b = loc.locate(img).bearings_frd
        assert b is not None
        assert max(_errors_px(cam, b, _true(pos, q, pts))) < 1.0


def test_distorted_lens_applied_by_opencv_maps_within_a_pixel():
    """Distortion applied to an ideal image with cv2.undistortPoints maps (the lens as a
    calibration would describe it), then noise; bearings through the calibrated model."""
    cam = CameraModel(640, 480, K, (-0.22, 0.05, 0.0008, -0.0006, 0.0))
    canvas, to_ne = _pad_canvas()
    u, v = np.meshgrid(np.arange(640, dtype=np.float32), np.arange(480, dtype=np.float32))
    ideal_px = cv2.undistortPoints(np.stack([u, v], -1).reshape(-1, 1, 2), np.asarray(K), cam.dist_coeffs,
                                   P=np.asarray(K)).reshape(480, 640, 2)
    loc = TargetLocator(cam, TARGET)
    pts = np.asarray(TARGET.points_m)
    for pos, q in POSES[:3]:
        # the ideal image is rendered larger, shifted so distorted corners stay inside it
        shift = np.array([280.0, 260.0], np.float32)
        Kbig = np.asarray(K).copy()
        Kbig[:2, 2] += shift
        ideal = _ideal_view(pos, q, Kbig, canvas, to_ne, (1200, 1000))
        m = (ideal_px + shift).astype(np.float32)
        img = cv2.remap(ideal, m[..., 0], m[..., 1], cv2.INTER_LINEAR, borderValue=110)
        img = np.clip(img + rng.normal(0, 3.0, img.shape), 0, 255).astype(np.uint8)
        b = loc.locate(img).bearings_frd
        assert b is not None
        assert max(_errors_px(cam, b, _true(pos, q, pts))) < 1.0


def test_wrong_ids_in_view_are_ignored():
    cam = default_camera()
    extra = ((7, 0.0, 0.0, 0.2), (2, 3.0, 3.0, 0.2))  # a stranger in the middle; a duplicate id 2 outside the pad
    r = target_renderer(cam, TARGET, extra_markers=extra[:1])
    pos, q = (0.0, 0.0, -2.0), (1.0, 0.0, 0.0, 0.0)
    view = TargetLocator(cam, TARGET).locate(r.render(pos, q))
    assert 7 in view.markers and view.used_ids == (0, 1, 2, 3)
    assert max(_errors_px(cam, view.bearings_frd, r.true_bearings(target_points_ned(TARGET), pos, q))) < 1.0


def test_partial_view_predicts_the_missing_points_from_the_seen_markers():
    cam = default_camera()
    r = target_renderer(cam, TARGET)
    pos, q = (-1.1, 1.2, -2.0), (1.0, 0.0, 0.0, 0.0)   # only the marker at (-0.5, +0.5) in view
    img = r.render(pos, q)
    truth = r.true_bearings(target_points_ned(TARGET), pos, q)
    view = TargetLocator(cam, TARGET).locate(img)
    assert 0 < sum(view.measured) < 4, view.measured
    assert max(_errors_px(cam, view.bearings_frd, truth)) < 2.0
    held = TargetLocator(cam, MarkerTarget(partial="hold")).locate(img)
    assert held.bearings_frd is None and "of 4 target points" in held.reason
    two = TargetLocator(cam, MarkerTarget(min_markers=2)).locate(img)
    assert (two.bearings_frd is None) == (len(two.used_ids) < 2)


def test_target_out_of_view_is_lost():
    cam = default_camera()
    r = target_renderer(cam, TARGET)
    view = TargetLocator(cam, TARGET).locate(r.render((6.0, 0.0, -2.0), (1.0, 0.0, 0.0, 0.0)))
    assert view.bearings_frd is None and view.reason == "no target marker in view"


@pytest.mark.parametrize("frame", [None, np.zeros((480, 640), np.uint8), np.full((480, 640, 3), 255, np.uint8),
                                   np.random.default_rng(0).integers(0, 256, (480, 640), dtype=np.uint8),
                                   np.zeros((0, 0), np.uint8), np.zeros((1, 1)), np.full((480, 640), np.nan),
                                   np.array(["not", "an", "image"]), b"\x00\x01corrupt", np.zeros((480, 640, 7), np.uint8)])
def test_blank_black_and_corrupt_frames_give_no_detection(frame):
    loc = TargetLocator(default_camera(), TARGET)
    assert detect_markers(make_detector(), frame) == {}
    assert loc.bearings(frame) is None


def test_frame_of_another_size_than_the_calibration_is_not_used():
    big = CameraModel.from_fov(1280, 960, 90.0)
    img = target_renderer(big, TARGET).render((0.0, 0.0, -2.0), (1.0, 0, 0, 0))
    view = TargetLocator(default_camera(), TARGET).locate(img)
    assert view.bearings_frd is None and "size" in view.reason


def test_apriltag_36h11_target():
    cam = default_camera()
    tg = MarkerTarget(ids=(10, 11, 12, 13), dictionary="apriltag_36h11", marker_size_m=0.32)
    r = target_renderer(cam, tg)
    pos, q = (0.2, -0.1, -2.2), euler_to_quat(0.05, 0.02, 0.3)
    b = TargetLocator(cam, tg).bearings(r.render(pos, q))
    assert b is not None and max(_errors_px(cam, b, r.true_bearings(target_points_ned(tg), pos, q))) < 1.0


def test_points_on_marker_corners():
    cam = default_camera()
    s = 0.6
    tg = MarkerTarget(points_m=((s / 2, -s / 2, 0.0), (s / 2, s / 2, 0.0), (-s / 2, s / 2, 0.0), (-s / 2, -s / 2, 0.0)),
                      ids=(5, 5, 5, 5), corners=(0, 1, 2, 3), marker_size_m=s)
    r = target_renderer(cam, tg)
    pos, q = (0.1, 0.2, -2.0), euler_to_quat(0.0, 0.05, 1.0)
    b = TargetLocator(cam, tg).bearings(r.render(pos, q))
    assert b is not None and max(_errors_px(cam, b, r.true_bearings(target_points_ned(tg), pos, q))) < 1.0


def test_exposure_and_motion_blur_options_change_the_image_and_still_detect():
    cam = default_camera()
    pos, q = (0.1, -0.1, -2.2), euler_to_quat(0.03, 0.02, 0.5)
    plain = target_renderer(cam, TARGET).render(pos, q)
    bright = target_renderer(cam, TARGET, options=RenderOptions(exposure=1.6)).render(pos, q)
    blurred = target_renderer(cam, TARGET, options=RenderOptions(exposure_s=0.01)).render(pos, q, (1.0, 0.0, 0.0))
    assert bright.mean() > plain.mean() + 20 and (bright == 255).mean() > (plain == 255).mean()
    # 1 rad/s roll for 30 ms: ~10 px of smear along the image's y axis, none along x
    smear = target_renderer(cam, TARGET, options=RenderOptions(exposure_s=0.03)).render(pos, q, (1.0, 0.0, 0.0))
    dy = np.abs(np.diff(smear.astype(float), axis=0)).mean() / np.abs(np.diff(plain.astype(float), axis=0)).mean()
    dx = np.abs(np.diff(smear.astype(float), axis=1)).mean() / np.abs(np.diff(plain.astype(float), axis=1)).mean()
    assert dy < 0.8 * dx  # smoothed along y more than along x
    truth = target_renderer(cam, TARGET).true_bearings(target_points_ned(TARGET), pos, q)
    for img in (bright, blurred):
        b = TargetLocator(cam, TARGET).bearings(img)
        assert b is not None and max(_errors_px(cam, b, truth)) < 1.0


@pytest.mark.parametrize("direction_deg", [0, 45, 90, 135, 180, 225, 270, 315])
def test_at_the_goal_the_target_is_kept_up_to_the_tilt_limit(direction_deg):
    """2 m above the pad with the default camera: markers leave the image from 19 deg of roll
    (27 of pitch); one is still in view at the 35 deg tilt limit, so the missing points are
    predicted and the target is never lost at the goal, in any direction of tilt."""
    from offboard.config import load_config

    cam = default_camera()
    r = target_renderer(cam, TARGET)
    loc = TargetLocator(cam, TARGET)
    limit = load_config().limits.max_tilt_deg
    a = np.radians(direction_deg)
    partial = 0
    for tilt in np.radians(np.arange(0.0, limit + 0.1, 5.0)):
        q = euler_to_quat(float(tilt * np.cos(a)), float(tilt * np.sin(a)), 0.0)
        view = loc.locate(r.render((0.0, 0.0, -2.0), q))
        assert view.bearings_frd is not None, (np.degrees(tilt), view.reason)
        partial += not all(view.measured)
        truth = r.true_bearings(target_points_ned(TARGET), (0.0, 0.0, -2.0), q)
        for err, measured in zip(_errors_px(cam, view.bearings_frd, truth), view.measured):
            assert err < (1.0 if measured else 5.0)  # predicted points lie off the image, up to 1 m away
    assert partial > 0  # the limit is beyond where the first marker leaves


def test_mount_and_offset_are_the_same_in_the_renderer_and_the_bearings():
    """A camera turned 90 deg (image top = forward), tilted 10 deg forward, 12 cm ahead of and
    5 cm below the body origin: bearings from its images are those from its optical centre."""
    cam = CameraModel.from_fov(640, 480, 90.0, mount_rpy_deg=(0.0, -10.0, 90.0), offset_frd_m=(0.12, 0.0, 0.05))
    r = target_renderer(cam, TARGET, options=RenderOptions(noise_gray=3.0, blur_px=0.5))
    loc = TargetLocator(cam, TARGET)
    for pos, q in POSES[:4]:
        b = loc.bearings(r.render(pos, q))
        assert b is not None
        truth = r.true_bearings(target_points_ned(TARGET), pos, q)
        assert max(_errors_px(cam, b, truth)) < 1.0
        # and not the bearings from the body origin: the offset matters at 2-3 m
        R = np.array(quat_to_rot(q)).reshape(3, 3)
        d = (target_points_ned(TARGET) - np.asarray(pos)) @ R
        from_origin = d / np.linalg.norm(d, axis=1, keepdims=True)
        assert max(_errors_px(cam, b, from_origin)) > 5.0
