"""Camera model: pinhole intrinsics with OpenCV distortion, image size and mount.

Frames: the camera frame is OpenCV's (x right in the image, y down in the image, z along the
optical axis). `R_body_cam` maps camera vectors into the body frame (FRD); zero mount
(roll, pitch, yaw = 0) makes camera x = body forward, y = body right, z = body down, the
convention of `offboard.vision.virtual` and the config's `camera.mount_rpy_deg`. A mount of
(0, 0, 90) deg is the usual "image top = forward" down-facing camera.

Distortion models: "pinhole" (OpenCV's radial/tangential k1 k2 p1 p2 [k3 [k4 k5 k6 ...]],
cv2.projectPoints / cv2.undistortPoints) and "fisheye" (equidistant k1..k4, cv2.fisheye).
Bearings are unit vectors from the camera's optical centre; `offset_frd_m` (the camera's
position in the body frame) is used by the renderer for the true view; the law, which knows
no ranges, servos the camera centre to the desired position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from offboard.errors import ConfigError
from offboard.frames import euler_to_quat, quat_to_rot

# iterate the undistortion to convergence (OpenCV's default is a fixed 5 iterations)
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)
MODELS = ("pinhole", "fisheye")


def mount_matrix(mount_rpy_deg) -> np.ndarray:
    """Camera -> body rotation (3x3) from the mount's roll, pitch, yaw (deg, ZYX)."""
    r, p, y = (math.radians(float(a)) for a in mount_rpy_deg)
    return np.array(quat_to_rot(euler_to_quat(r, p, y)), dtype=float).reshape(3, 3)


@dataclass(frozen=True)
class CameraModel:
    """An intrinsically calibrated camera on the vehicle.

    width_px, height_px: image size. K: 3x3 camera matrix (px). dist: distortion coefficients
    (pinhole: 4, 5, 8, 12 or 14; fisheye: 4). model: "pinhole" | "fisheye".
    mount_rpy_deg: camera -> body rotation; offset_frd_m: optical centre in the body frame (m).
    """

    width_px: int
    height_px: int
    K: tuple
    dist: tuple = ()
    model: str = "pinhole"
    mount_rpy_deg: tuple = (0.0, 0.0, 0.0)
    offset_frd_m: tuple = (0.0, 0.0, 0.0)
    _K: np.ndarray = field(init=False, repr=False, compare=False)
    _D: np.ndarray = field(init=False, repr=False, compare=False)
    _R: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.model not in MODELS:
            raise ConfigError(f"camera model {self.model!r}: expected one of {', '.join(MODELS)}")
        K = np.asarray(self.K, dtype=float).reshape(3, 3)
        D = np.asarray(self.dist, dtype=float).ravel()
        if self.model == "fisheye" and D.size not in (0, 4):
            raise ConfigError(f"fisheye distortion needs 4 coefficients, got {D.size}")
        if self.model == "pinhole" and D.size not in (0, 4, 5, 8, 12, 14):
            raise ConfigError(f"pinhole distortion needs 4, 5, 8, 12 or 14 coefficients, got {D.size}")
        if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0 and np.all(np.isfinite(D))):
            raise ConfigError("camera matrix must be finite with positive focal lengths")
        if int(self.width_px) <= 0 or int(self.height_px) <= 0:
            raise ConfigError(f"image size {self.width_px}x{self.height_px} must be positive")
        if self.model == "fisheye" and D.size == 0:
            D = np.zeros(4)
        object.__setattr__(self, "_K", K)
        object.__setattr__(self, "_D", D)
        object.__setattr__(self, "_R", mount_matrix(self.mount_rpy_deg))

    # --- construction ------------------------------------------------------------------------
    @classmethod
    def from_fov(cls, width_px: int = 640, height_px: int = 480, hfov_deg: float = 90.0, **kw) -> "CameraModel":
        """An ideal (undistorted, square-pixel, centred) camera of a horizontal field of view."""
        f = (width_px / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        K = ((f, 0.0, width_px / 2.0), (0.0, f, height_px / 2.0), (0.0, 0.0, 1.0))
        return cls(width_px, height_px, K, **kw)

    def with_mount(self, mount_rpy_deg=None, offset_frd_m=None) -> "CameraModel":
        return CameraModel(self.width_px, self.height_px, self.K, self.dist, self.model,
                           tuple(mount_rpy_deg) if mount_rpy_deg is not None else self.mount_rpy_deg,
                           tuple(offset_frd_m) if offset_frd_m is not None else self.offset_frd_m)

    @property
    def camera_matrix(self) -> np.ndarray:
        return self._K.copy()

    @property
    def dist_coeffs(self) -> np.ndarray:
        return self._D.copy()

    @property
    def R_body_cam(self) -> np.ndarray:
        """Camera -> body rotation (3x3)."""
        return self._R.copy()

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view of the undistorted model (deg), from fx and the width."""
        return math.degrees(2.0 * math.atan2(self.width_px / 2.0, self._K[0, 0]))

    @property
    def pixel_angle_rad(self) -> float:
        """Angle of one pixel at the image centre (rad)."""
        return 1.0 / float(self._K[0, 0])

    def check_size(self, width_px: int, height_px: int, what: str = "frame") -> None:
        """A ConfigError when an image is not of the calibrated size (a wrong calibration
        would give silently wrong bearings)."""
        if (int(width_px), int(height_px)) != (int(self.width_px), int(self.height_px)):
            raise ConfigError(f"{what} is {width_px}x{height_px} but the calibration is for "
                              f"{self.width_px}x{self.height_px}: use the calibration of this camera and resolution")

    # --- pixels <-> bearings -----------------------------------------------------------------
    def normalized(self, pixels_px) -> np.ndarray:
        """Undistorted normalised image coordinates (x/z, y/z), Nx2, of pixel positions Nx2."""
        pts = np.asarray(pixels_px, dtype=np.float64).reshape(-1, 1, 2)
        if pts.shape[0] == 0:
            return np.zeros((0, 2))
        if self.model == "fisheye":
            out = cv2.fisheye.undistortPoints(pts, self._K, self._D, criteria=_UNDISTORT_CRITERIA)
        elif self._D.size:
            out = cv2.undistortPoints(pts, self._K, self._D, criteria=_UNDISTORT_CRITERIA)
        else:
            k = self._K
            xy = pts.reshape(-1, 2)
            y = (xy[:, 1] - k[1, 2]) / k[1, 1]
            x = (xy[:, 0] - k[0, 2] - k[0, 1] * y) / k[0, 0]
            return np.stack([x, y], axis=1)
        return out.reshape(-1, 2)

    def bearings_cam(self, pixels_px) -> np.ndarray:
        """Unit bearings (camera frame) Nx3 of pixel positions Nx2 (distorted image)."""
        xy = self.normalized(pixels_px)
        v = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    def bearings_body(self, pixels_px) -> np.ndarray:
        """Unit bearings (body FRD) Nx3 of pixel positions Nx2, through the mount."""
        return self.bearings_cam(pixels_px) @ self._R.T

    def project_cam(self, points_cam) -> tuple[np.ndarray, np.ndarray]:
        """Pixels Nx2 of points (or bearings) Nx3 in the camera frame, and a mask of those in
        front of the camera (z > 0; others get NaN pixels). Distortion included."""
        P = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)
        front = P[:, 2] > 1e-9
        out = np.full((P.shape[0], 2), np.nan)
        if np.any(front):
            Q = P[front].reshape(-1, 1, 3)
            z = np.zeros(3)
            if self.model == "fisheye":
                px, _ = cv2.fisheye.projectPoints(Q, z, z, self._K, self._D)
            else:
                px, _ = cv2.projectPoints(Q, z, z, self._K, self._D if self._D.size else None)
            out[front] = px.reshape(-1, 2)
        return out, front

    def project_body(self, points_body) -> tuple[np.ndarray, np.ndarray]:
        """Pixels Nx2 of points (or bearings) Nx3 given in the body frame (from the optical
        centre), and the in-front mask."""
        return self.project_cam(np.asarray(points_body, dtype=float).reshape(-1, 3) @ self._R)

    def in_image(self, pixels_px, margin_px: float = 0.0) -> np.ndarray:
        """Mask of pixel positions inside the image (at least margin_px from the border)."""
        p = np.asarray(pixels_px, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return ((p[:, 0] >= margin_px) & (p[:, 0] <= self.width_px - 1 - margin_px)
                    & (p[:, 1] >= margin_px) & (p[:, 1] <= self.height_px - 1 - margin_px))


def default_camera(mount_rpy_deg=(0.0, 0.0, 0.0)) -> CameraModel:
    """The realistic default: 640x480, 90 deg horizontal field of view (about 74 deg
    vertical, 106 deg diagonal), no distortion, looking down (zero mount)."""
    return CameraModel.from_fov(640, 480, 90.0, mount_rpy_deg=tuple(mount_rpy_deg))
