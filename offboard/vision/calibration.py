"""Calibration files and calibration from board images.

Reads the files OpenCV users already have: YAML/XML written by cv2.FileStorage with the keys
of OpenCV's calibration sample (camera_matrix, distortion_coefficients, image_width,
image_height; optional distortion_model "fisheye"/"equidistant", or fisheye_model: 1), and
ROS camera_info YAML (camera_matrix/distortion_coefficients as {rows, cols, data},
distortion_model plumb_bob | rational_polynomial | equidistant). Writes the OpenCV form.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from offboard.errors import ConfigError
from offboard.vision.camera import CameraModel

FISHEYE_NAMES = ("fisheye", "equidistant", "kannala_brandt")


def _model_name(name: str) -> str:
    return "fisheye" if name.strip().lower() in FISHEYE_NAMES else "pinhole"


def _parse_ros_yaml(text: str) -> dict:
    """The small YAML subset of ROS camera_info files: top-level scalars and one level of
    maps whose `data` is a flow list (possibly over several lines)."""
    out: dict = {}
    current: dict | None = None
    text = re.sub(r"#.*", "", text)
    # join flow lists over several lines
    text = re.sub(r"\[[^\]]*\]", lambda m: " ".join(m.group(0).split()), text)
    for raw in text.splitlines():
        if not raw.strip() or raw.strip() in ("---", "..."):
            continue
        indented = raw[0] in " \t"
        key, sep, val = raw.strip().partition(":")
        if not sep:
            raise ConfigError(f"not a camera_info YAML line: {raw.strip()!r}")
        val = val.strip()
        if val.startswith("["):
            try:
                val = [float(x) for x in val.strip("[] ").split(",") if x.strip()]
            except ValueError:
                raise ConfigError(f"bad number list in {key!r}") from None
        elif val.startswith("!!"):
            val = ""
        if indented and current is not None:
            current[key] = val
        elif val == "":
            current = out[key] = {}
        else:
            current = None
            out[key] = val.strip("'\"")
    return out


def _load_ros(path: Path) -> CameraModel:
    d = _parse_ros_yaml(path.read_text())
    try:
        w, h = int(float(d["image_width"])), int(float(d["image_height"]))
        K = np.asarray(d["camera_matrix"]["data"], dtype=float).reshape(3, 3)
        D = tuple(d.get("distortion_coefficients", {}).get("data", ()) or ())
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: camera_info YAML without {exc}") from None
    model = _model_name(str(d.get("distortion_model", "plumb_bob")))
    return CameraModel(w, h, tuple(map(tuple, K)), D, model)


def _load_opencv(path: Path) -> CameraModel:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened():
            raise ConfigError(f"{path}: not an OpenCV YAML/XML calibration file")
        K = fs.getNode("camera_matrix").mat()
        D = fs.getNode("distortion_coefficients").mat()
        w, h = fs.getNode("image_width").real(), fs.getNode("image_height").real()
        name = fs.getNode("distortion_model").string() if not fs.getNode("distortion_model").empty() else ""
        fisheye = (not fs.getNode("fisheye_model").empty()) and fs.getNode("fisheye_model").real() != 0
    finally:
        fs.release()
    if K is None or K.shape != (3, 3):
        raise ConfigError(f"{path}: no 3x3 camera_matrix")
    if not (w > 0 and h > 0):
        raise ConfigError(f"{path}: image_width and image_height are needed (the calibration's image size)")
    model = "fisheye" if fisheye else _model_name(name or "plumb_bob")
    dist = tuple(np.asarray(D, dtype=float).ravel()) if D is not None else ()
    return CameraModel(int(w), int(h), tuple(map(tuple, K)), dist, model)


def load_calibration(path, mount_rpy_deg=(0.0, 0.0, 0.0), offset_frd_m=(0.0, 0.0, 0.0)) -> CameraModel:
    """A CameraModel from an OpenCV (YAML/XML) or ROS camera_info calibration file.
    Raises ConfigError naming the file when it is missing or unusable."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"calibration file {p} not found")
    head = p.read_bytes()[:200].decode("utf-8", "replace")
    try:
        if head.lstrip().startswith(("%YAML", "<?xml", "<opencv_storage")) or p.suffix.lower() == ".xml":
            cam = _load_opencv(p)
        else:
            cam = _load_ros(p)
    except cv2.error as exc:
        raise ConfigError(f"{p}: unreadable calibration ({exc.msg if hasattr(exc, 'msg') else exc})") from None
    return cam.with_mount(mount_rpy_deg, offset_frd_m)


def save_calibration(path, cam: CameraModel, rms_px: float | None = None) -> None:
    """Write the OpenCV calibration sample's keys (and distortion_model, avg_reprojection_error)."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", int(cam.width_px))
    fs.write("image_height", int(cam.height_px))
    fs.write("camera_matrix", cam.camera_matrix)
    fs.write("distortion_coefficients", cam.dist_coeffs.reshape(1, -1))
    fs.write("distortion_model", "fisheye" if cam.model == "fisheye" else "plumb_bob")
    if cam.model == "fisheye":
        fs.write("fisheye_model", 1)
    if rms_px is not None:
        fs.write("avg_reprojection_error", float(rms_px))
    fs.release()


@dataclass(frozen=True)
class Board:
    """A calibration board. kind: chessboard | charuco. cols x rows: inner corners
    (chessboard, as cv2.findChessboardCorners counts them) or squares (charuco);
    square_m: square side (m); marker_m: charuco marker side; dictionary: charuco's ArUco set."""

    kind: str
    cols: int
    rows: int
    square_m: float
    marker_m: float = 0.0
    dictionary: str = "4x4_50"

    def object_points(self) -> np.ndarray:
        """Inner corners in the board plane (x along cols, y along rows, z = 0), m."""
        g = np.mgrid[0:self.cols, 0:self.rows].T.reshape(-1, 2)
        return np.concatenate([g * self.square_m, np.zeros((g.shape[0], 1))], axis=1).astype(np.float32)


def parse_board(text: str) -> Board:
    """'chessboard:9x6:0.025' or 'charuco:5x7:0.04:0.03[:DICT]'. Raises ConfigError."""
    parts = text.strip().split(":")
    try:
        kind = parts[0].lower()
        cols, rows = (int(x) for x in parts[1].lower().split("x"))
        square = float(parts[2])
        if kind == "chessboard" and len(parts) == 3:
            b = Board(kind, cols, rows, square)
        elif kind == "charuco" and len(parts) in (4, 5):
            b = Board(kind, cols, rows, square, float(parts[3]), parts[4] if len(parts) == 5 else "4x4_50")
        else:
            raise ValueError
    except (ValueError, IndexError):
        raise ConfigError(f"bad --board {text!r}: expected chessboard:COLSxROWS:SQUARE_M "
                          "or charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]") from None
    if min(b.cols, b.rows) < 2 or not b.square_m > 0 or (kind == "charuco" and not 0 < b.marker_m < b.square_m):
        raise ConfigError(f"bad --board {text!r}: at least 2x2, sizes > 0 (charuco: marker < square)")
    return b


def find_board(gray: np.ndarray, board: Board):
    """(image points Nx2 float32, object points Nx3 float32) of one view, or None."""
    if board.kind == "chessboard":
        ok, corners = cv2.findChessboardCorners(gray, (board.cols, board.rows),
                                                cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not ok:
            return None
        corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4))
        return corners.reshape(-1, 2), board.object_points()
    from offboard.vision.detect import dictionary_by_name

    cb = cv2.aruco.CharucoBoard((board.cols, board.rows), board.square_m, board.marker_m,
                                dictionary_by_name(board.dictionary))
    ch_corners, ch_ids, _, _ = cv2.aruco.CharucoDetector(cb).detectBoard(gray)
    if ch_ids is None or len(ch_ids) < 6:
        return None
    obj = cb.getChessboardCorners()[ch_ids.ravel()]
    return ch_corners.reshape(-1, 2).astype(np.float32), obj.astype(np.float32)


def calibrate(images, board: Board, model: str = "pinhole") -> tuple[CameraModel, float, int]:
    """Calibrate from gray or BGR images of one size: (camera, RMS reprojection error px,
    views used). Raises ConfigError when too few views show the board."""
    img_pts, obj_pts, size = [], [], None
    for img in images:
        gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        if size is None:
            size = (gray.shape[1], gray.shape[0])
        elif (gray.shape[1], gray.shape[0]) != size:
            raise ConfigError(f"images of different sizes: {size} and {(gray.shape[1], gray.shape[0])}")
        found = find_board(gray, board)
        if found is not None:
            img_pts.append(found[0])
            obj_pts.append(found[1])
    if len(img_pts) < 3:
        raise ConfigError(f"the board was found in {len(img_pts)} image(s); at least 3 views are needed")
    if model == "fisheye":
        K, D = np.zeros((3, 3)), np.zeros((4, 1))
        rms, K, D, _, _ = cv2.fisheye.calibrate([o.reshape(-1, 1, 3).astype(np.float64) for o in obj_pts],
                                                [i.reshape(-1, 1, 2).astype(np.float64) for i in img_pts], size, K, D,
                                                flags=cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW)
    else:
        rms, K, D, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    cam = CameraModel(size[0], size[1], tuple(map(tuple, K)), tuple(np.asarray(D).ravel()), model)
    return cam, float(rms), len(img_pts)
