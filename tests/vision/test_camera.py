"""Camera model: pixel <-> bearing round trips per distortion model, calibration files."""

import math

import numpy as np
import pytest

from offboard.errors import ConfigError
from offboard.vision.calibration import load_calibration, save_calibration
from offboard.vision.camera import CameraModel, default_camera

pytestmark = pytest.mark.unit

K = ((400.0, 0.0, 322.5), (0.0, 398.0, 238.0), (0.0, 0.0, 1.0))
MODELS = {
    "none": CameraModel(640, 480, K),
    "radial-tangential": CameraModel(640, 480, K, (-0.28, 0.09, 0.0012, -0.0008, -0.012)),
    "rational": CameraModel(640, 480, K, (0.1, -0.05, 0.001, 0.002, 0.01, 0.05, -0.01, 0.004)),
    "fisheye": CameraModel(640, 480, K, (0.05, -0.01, 0.002, -0.001), "fisheye"),
}


def _bearings_in_view(n=200, half_angle_deg=40.0, seed=1):
    rng = np.random.default_rng(seed)
    th = np.radians(half_angle_deg) * np.sqrt(rng.random(n))
    ph = rng.random(n) * 2 * np.pi
    return np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=1)


@pytest.mark.parametrize("name", MODELS)
def test_project_then_undistort_gives_the_bearing_back(name):
    cam = MODELS[name]
    b = _bearings_in_view()
    px, front = cam.project_cam(b)
    assert front.all()
    back = cam.bearings_cam(px)
    assert np.max(np.linalg.norm(back - b, axis=1)) < 1e-9


@pytest.mark.parametrize("name", MODELS)
def test_pixel_to_bearing_to_pixel(name):
    cam = MODELS[name]
    u, v = np.meshgrid(np.linspace(40, 600, 15), np.linspace(40, 440, 11))
    px = np.stack([u.ravel(), v.ravel()], axis=1)
    again, _ = cam.project_cam(cam.bearings_cam(px))
    assert np.max(np.abs(again - px)) < 1e-6


def test_mount_rotates_camera_bearings_into_the_body_frame():
    cam = default_camera(mount_rpy_deg=(0.0, 0.0, 90.0))  # image top = forward
    b = cam.bearings_body([[320.0, 0.0], [639.0, 240.0]])
    assert b[0][0] > 0.5 and abs(b[0][1]) < 1e-9   # top of the image: forward
    assert b[1][1] > 0.5 and abs(b[1][0]) < 1e-9   # right of the image: right
    px, front = cam.project_body(b)
    assert front.all() and np.allclose(px, [[320.0, 0.0], [639.0, 240.0]], atol=1e-9)


def test_points_behind_the_camera_are_not_projected():
    px, front = default_camera().project_cam([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]])
    assert list(front) == [True, False, False] and np.isnan(px[1]).all()


def test_default_camera_is_a_real_one():
    cam = default_camera()
    assert (cam.width_px, cam.height_px) == (640, 480)
    assert abs(cam.hfov_deg - 90.0) < 1e-9
    assert math.isclose(cam.pixel_angle_rad, 1 / 320.0)


@pytest.mark.parametrize("name", ["radial-tangential", "fisheye"])
@pytest.mark.parametrize("ext", ["yaml", "xml"])
def test_opencv_calibration_file_round_trip(tmp_path, name, ext):
    cam = MODELS[name]
    p = tmp_path / f"calib.{ext}"
    save_calibration(p, cam, 0.21)
    got = load_calibration(p, mount_rpy_deg=(0, 0, 90))
    assert got.model == cam.model and (got.width_px, got.height_px) == (640, 480)
    assert np.allclose(got.camera_matrix, cam.camera_matrix) and np.allclose(got.dist_coeffs, cam.dist_coeffs)
    assert got.mount_rpy_deg == (0, 0, 90)


def test_file_written_like_opencvs_calibration_sample(tmp_path):
    import cv2

    p = tmp_path / "out_camera_data.xml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("calibration_time", "Wed Dec 16")
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", np.array(K))
    fs.write("distortion_coefficients", np.array([[-0.28], [0.09], [0.0012], [-0.0008], [-0.012]]))
    fs.write("avg_reprojection_error", 0.3)
    fs.release()
    got = load_calibration(p)
    assert got.model == "pinhole" and np.allclose(got.dist_coeffs, MODELS["radial-tangential"].dist_coeffs)


ROS = """image_width: 640
image_height: 480
camera_name: down
camera_matrix:
  rows: 3
  cols: 3
  data: [400.0, 0.0, 322.5,
         0.0, 398.0, 238.0, 0.0, 0.0, 1.0]
distortion_model: {model}
distortion_coefficients:
  rows: 1
  cols: {n}
  data: [{d}]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
"""


@pytest.mark.parametrize("model,coeffs,want", [("plumb_bob", (-0.28, 0.09, 0.0012, -0.0008, -0.012), "pinhole"),
                                                ("equidistant", (0.05, -0.01, 0.002, -0.001), "fisheye")])
def test_ros_camera_info_yaml(tmp_path, model, coeffs, want):
    p = tmp_path / "camera_info.yaml"
    p.write_text(ROS.format(model=model, n=len(coeffs), d=", ".join(map(str, coeffs))))
    got = load_calibration(p)
    assert got.model == want and np.allclose(got.camera_matrix, np.array(K)) and np.allclose(got.dist_coeffs, coeffs)


def test_calibration_of_the_wrong_image_size_is_a_clear_error():
    with pytest.raises(ConfigError, match="1280x720 but the calibration is for 640x480"):
        default_camera().check_size(1280, 720)


@pytest.mark.parametrize("text", ["", "image_width: 640\n", "garbage without colon\n"])
def test_unusable_calibration_files_raise_config_error(tmp_path, text):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError):
        load_calibration(p)
    with pytest.raises(ConfigError, match="not found"):
        load_calibration(tmp_path / "missing.yaml")


def test_bad_models_are_refused():
    with pytest.raises(ConfigError):
        CameraModel(640, 480, K, (0.1, 0.2, 0.3), "pinhole")
    with pytest.raises(ConfigError):
        CameraModel(640, 480, K, (0.1,) * 5, "fisheye")
    with pytest.raises(ConfigError):
        CameraModel(640, 480, K, (), "kannala")
