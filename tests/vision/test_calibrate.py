"""Calibration from rendered chessboard images recovers the lens; `offboard calibrate`."""

import cv2
import numpy as np
import pytest

from offboard.errors import ConfigError
from offboard.frames import euler_to_quat
from offboard.vision.calibration import Board, calibrate, load_calibration, parse_board
from offboard.vision.camera import CameraModel
from offboard.vision.render import PlaneTexture, RenderOptions, Renderer

pytestmark = pytest.mark.unit
LENS = CameraModel(640, 480, ((330.0, 0.0, 318.0), (0.0, 331.0, 244.0), (0.0, 0.0, 1.0)), (-0.21, 0.045, 0.0007, -0.0004, 0.0))
BOARD = Board("chessboard", 9, 6, 0.04)


def _chessboard_texture(res_m=0.001, half_m=1.5):
    n = int(round(2 * half_m / res_m))
    img = np.full((n, n), 170, np.uint8)
    sq = int(round(BOARD.square_m / res_m))
    cols, rows = BOARD.cols + 1, BOARD.rows + 1
    r0, c0 = n // 2 - rows * sq // 2, n // 2 - cols * sq // 2
    img[r0 - sq:r0 + (rows + 1) * sq, c0 - sq:c0 + (cols + 1) * sq] = 255  # white margin
    for i in range(rows):
        for j in range(cols):
            if (i + j) % 2 == 0:
                img[r0 + i * sq:r0 + (i + 1) * sq, c0 + j * sq:c0 + (j + 1) * sq] = 0
    return PlaneTexture(img, res_m, half_m, -half_m)


def _views(n=24, seed=2):
    r = Renderer(LENS, _chessboard_texture(), options=RenderOptions(noise_gray=2.0, blur_px=0.5, seed=seed))
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        roll, pitch = rng.uniform(-0.45, 0.45, 2)
        h = rng.uniform(0.45, 0.7)
        yaw = rng.uniform(-3.1, 3.1)
        # look back at the board centre from above, tilted: the optical axis through it
        dn, de = -h * np.tan(pitch), h * np.tan(roll) / np.cos(pitch)
        an, ae = rng.uniform(-0.2, 0.2, 2)  # aim off the board centre: corners of the image too
        pos = (an + dn * np.cos(yaw) - de * np.sin(yaw), ae + dn * np.sin(yaw) + de * np.cos(yaw), -h)
        out.append(r.render(pos, euler_to_quat(roll, pitch, yaw)))
    return out


def test_calibration_from_rendered_chessboards_recovers_the_lens():
    cam, rms, used = calibrate(_views(), BOARD)
    assert used >= 10
    assert rms < 0.3
    K, K0 = cam.camera_matrix, LENS.camera_matrix
    assert abs(K[0, 0] / K0[0, 0] - 1) < 0.01 and abs(K[1, 1] / K0[1, 1] - 1) < 0.01
    # the distortion is recovered where the views covered the image (the board's corners
    # reach ~230 px from the centre; beyond, k3 extrapolates as any calibration does)
    u, v = np.meshgrid(np.linspace(100, 540, 12), np.linspace(30, 450, 9))
    px = np.stack([u.ravel(), v.ravel()], 1)
    px = px[np.hypot(px[:, 0] - 320, px[:, 1] - 240) < 230]
    err = np.arccos(np.clip(np.sum(cam.bearings_cam(px) * LENS.bearings_cam(px), 1), -1, 1)) * K0[0, 0]
    assert np.max(err) < 1.0  # px-equivalent


def test_calibrate_command_writes_a_file_the_pipeline_loads(tmp_path, capsys):
    from offboard.commands import calibrate as cmd

    for i, img in enumerate(_views(8, seed=5)):
        cv2.imwrite(str(tmp_path / f"board{i:02d}.png"), img)
    (tmp_path / "broken.png").write_bytes(b"\x89PNG not really")
    import argparse

    p = argparse.ArgumentParser()
    cmd.add_arguments(p)
    out = tmp_path / "calib.yaml"
    assert cmd.run(p.parse_args([str(tmp_path), "--board", "chessboard:9x6:0.04", "-o", str(out)])) == 0
    text = capsys.readouterr().out
    assert "RMS reprojection error:" in text
    cam = load_calibration(out)
    assert (cam.width_px, cam.height_px) == (640, 480) and abs(cam.camera_matrix[0, 0] / 330.0 - 1) < 0.02


@pytest.mark.parametrize("text", ["chessboard:9x6", "chess:9x6:0.04", "chessboard:9by6:0.04", "chessboard:1x6:0.04",
                                  "charuco:5x7:0.04:0.05", "chessboard:9x6:-1"])
def test_bad_board_specs(text):
    with pytest.raises(ConfigError, match="--board"):
        parse_board(text)


def test_too_few_views_is_a_clear_error():
    with pytest.raises(ConfigError, match="at least 3 views"):
        calibrate([np.zeros((480, 640), np.uint8)] * 3, BOARD)


def test_charuco_board_calibration():
    board = parse_board("charuco:7x5:0.04:0.03")
    cb = cv2.aruco.CharucoBoard((7, 5), 0.04, 0.03, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    res, half = 0.001, 1.5
    n = int(round(2 * half / res))
    img = np.full((n, n), 170, np.uint8)
    art = cb.generateImage((280, 200), marginSize=0, borderBits=1)
    r0, c0 = n // 2 - 100, n // 2 - 140
    img[r0 - 20:r0 + 220, c0 - 20:c0 + 300] = 255
    img[r0:r0 + 200, c0:c0 + 280] = art
    r = Renderer(LENS, PlaneTexture(img, res, half, -half), options=RenderOptions(noise_gray=2.0, blur_px=0.5))
    rng = np.random.default_rng(4)
    views = []
    for _ in range(16):
        roll, pitch = rng.uniform(-0.4, 0.4, 2)
        h, yaw = rng.uniform(0.35, 0.5), rng.uniform(-3.1, 3.1)
        dn, de = -h * np.tan(pitch), h * np.tan(roll) / np.cos(pitch)
        an, ae = rng.uniform(-0.1, 0.1, 2)
        pos = (an + dn * np.cos(yaw) - de * np.sin(yaw), ae + dn * np.sin(yaw) + de * np.cos(yaw), -h)
        views.append(r.render(pos, euler_to_quat(roll, pitch, yaw)))
    cam, rms, used = calibrate(views, board)
    assert used >= 8 and rms < 0.3
    assert abs(cam.camera_matrix[0, 0] / LENS.camera_matrix[0, 0] - 1) < 0.01
