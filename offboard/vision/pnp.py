"""The pad's pose from its corners' image points (cv2.solvePnP), for the PBVS baseline.

Input points are normalised image coordinates (x, y) = (b_x, b_y) / b_z of the corners in the
camera frame (so the camera matrix is the identity and there is no distortion: an undistorted,
calibrated image, or the bearings themselves). Model points are the corners in the pad's own
frame (m, z = 0 for a flat pad). Output: R_cm (9-tuple, row-major: pad frame -> camera frame)
and t_cm_m (the pad origin in the camera frame, m), or None when solvePnP fails.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from offboard.types import Mat3, Vec3


def pad_pose(image_points: Sequence[tuple[float, float]], model_points_m: Sequence[Vec3]) -> tuple[Mat3, Vec3] | None:
    """solvePnP (IPPE for a planar pad of >= 4 points, else iterative); None on failure."""
    if len(image_points) != len(model_points_m) or len(image_points) < 4:
        return None
    obj = np.asarray(model_points_m, dtype=np.float64).reshape(-1, 1, 3)
    img = np.asarray(image_points, dtype=np.float64).reshape(-1, 1, 2)
    if not (np.all(np.isfinite(obj)) and np.all(np.isfinite(img))):
        return None
    planar = bool(np.allclose(obj[:, 0, 2], obj[0, 0, 2]))
    flags = cv2.SOLVEPNP_IPPE if planar else cv2.SOLVEPNP_ITERATIVE
    try:
        ok, rvec, tvec = cv2.solvePnP(obj, img, np.eye(3), None, flags=flags)
    except cv2.error:
        return None
    if not ok or not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
        return None
    R, _ = cv2.Rodrigues(rvec)
    return tuple(float(v) for v in R.reshape(-1)), tuple(float(v) for v in tvec.reshape(-1))  # type: ignore[return-value]
