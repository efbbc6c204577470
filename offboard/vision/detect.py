"""Marker detection (ArUco, AprilTag 36h11) and the target's bearings from one image.

Target: each configured target point (config `target.points_m`, NED offsets from the target
centre, in order) is a marker's centre or one of its corners (`MarkerTarget.ids` /
`.corners`). Markers lie flat on the ground printed face up with their top edge towards
North: OpenCV's corner order (top-left, top-right, bottom-right, bottom-left) is then
(N+, E-), (N+, E+), (N-, E+), (N-, E-) about the marker centre, half a side each way.

A marker centre's image is the intersection of its corner diagonals in undistorted
coordinates (exact under perspective, unlike the mean of the corners).

Partial visibility (`partial`):
- "homography" (default): a planar target's undistorted image is a homography of the
  target plane, so missing points are predicted from the homography fitted to every corner
  of the markers that are seen. Exact for a flat pad; the law gets every point, unchanged
  weights. Needs `min_markers` markers (default 1: one marker's 4 corners fix it).
- "hold": every point must be seen.
Fewer than that -> None: "target lost" (the mission holds after safety.target_timeout_s and
re-acquires when the target is seen again). Marker ids not in the target are ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from offboard.errors import ConfigError
from offboard.vision.camera import CameraModel

DICTIONARIES = {
    "4x4_50": cv2.aruco.DICT_4X4_50, "4x4_100": cv2.aruco.DICT_4X4_100, "4x4_250": cv2.aruco.DICT_4X4_250,
    "5x5_50": cv2.aruco.DICT_5X5_50, "5x5_100": cv2.aruco.DICT_5X5_100, "6x6_50": cv2.aruco.DICT_6X6_50,
    "6x6_250": cv2.aruco.DICT_6X6_250, "aruco_original": cv2.aruco.DICT_ARUCO_ORIGINAL,
    "apriltag_36h11": cv2.aruco.DICT_APRILTAG_36h11, "apriltag_16h5": cv2.aruco.DICT_APRILTAG_16h5,
}
CENTRE = -1
EDGE_MARGIN_PX = 4.0   # a marker closer than this to the frame's edge is about to leave the view
# corner offsets (N, E) of a unit marker about its centre, in OpenCV's corner order
CORNER_NE = np.array([[0.5, -0.5], [0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5]])


def dictionary_by_name(name: str):
    key = name.strip().lower().removeprefix("dict_")
    if key not in DICTIONARIES:
        raise ConfigError(f"marker dictionary {name!r}: expected one of {', '.join(DICTIONARIES)}")
    return cv2.aruco.getPredefinedDictionary(DICTIONARIES[key])


@dataclass(frozen=True)
class MarkerTarget:
    """Which marker (and which part of it) each target point is.

    ids[i]: marker id of target point i; corners[i]: -1 = the marker centre, 0..3 = that
    corner (OpenCV order); empty = all centres. marker_size_m: printed black square side (m);
    sizes_m: ((id, side_m), ...) for markers of another size (a nested pad's small marker).
    points_m: the target points (NED offsets, m; normally config target.points_m).
    """

    points_m: tuple = ((0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0))
    ids: tuple = (0, 1, 2, 3)
    corners: tuple = ()
    marker_size_m: float = 0.3
    dictionary: str = "4x4_50"
    partial: str = "homography"
    min_markers: int = 1
    sizes_m: tuple = ()

    def __post_init__(self):
        if len(self.ids) != len(self.points_m):
            raise ConfigError(f"{len(self.ids)} marker ids for {len(self.points_m)} target points")
        if self.corners and len(self.corners) != len(self.ids):
            raise ConfigError(f"{len(self.corners)} marker corners for {len(self.ids)} target points")
        if any(c not in (CENTRE, 0, 1, 2, 3) for c in self.corners):
            raise ConfigError("marker corners must be -1 (centre) or 0..3")
        if self.partial not in ("homography", "hold"):
            raise ConfigError(f"partial visibility rule {self.partial!r}: expected homography or hold")
        if not self.marker_size_m > 0:
            raise ConfigError("marker_size_m must be > 0")
        if any(not size > 0 for _, size in self.sizes_m):
            raise ConfigError("marker sizes must be > 0")
        dictionary_by_name(self.dictionary)
        squares = [(m, c, self.size_of(m)) for m, c in self.marker_centres_ne().items()]
        for k, (m1, c1, s1) in enumerate(squares):
            for m2, c2, s2 in squares[:k]:
                if np.all(np.abs(c1 - c2) < (s1 + s2) / 2.0):
                    raise ConfigError(f"markers {m2} and {m1} overlap on the pad")

    def size_of(self, marker_id: int) -> float:
        """Printed side of a marker (m)."""
        for mid, size in self.sizes_m:
            if int(mid) == int(marker_id):
                return float(size)
        return self.marker_size_m

    def corner_of(self, i: int) -> int:
        return self.corners[i] if self.corners else CENTRE

    def marker_centres_ne(self) -> dict[int, np.ndarray]:
        """Marker id -> centre (N, E) in the target plane (m), from the points that name it."""
        out: dict[int, np.ndarray] = {}
        for i, (mid, p) in enumerate(zip(self.ids, self.points_m)):
            c = self.corner_of(i)
            ne = np.array(p[:2], dtype=float)
            if c != CENTRE:
                ne = ne - CORNER_NE[c] * self.size_of(mid)
            out.setdefault(int(mid), ne)
        return out

    def marker_corners_ne(self) -> dict[int, np.ndarray]:
        """Marker id -> its 4 corners (N, E) in OpenCV order (m)."""
        return {m: c + CORNER_NE * self.size_of(m) for m, c in self.marker_centres_ne().items()}

    @property
    def planar(self) -> bool:
        zs = [p[2] for p in self.points_m]
        return max(zs) - min(zs) < 1e-9


def make_detector(dictionary: str = "4x4_50", subpix: bool = True) -> cv2.aruco.ArucoDetector:
    """An ArucoDetector with sub-pixel corner refinement."""
    params = cv2.aruco.DetectorParameters()
    if subpix:
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        params.cornerRefinementWinSize = 4
        params.cornerRefinementMinAccuracy = 0.01
    return cv2.aruco.ArucoDetector(dictionary_by_name(dictionary), params)


def to_gray(frame) -> np.ndarray | None:
    """An 8-bit gray image of a frame, or None for anything that is not an image."""
    if not isinstance(frame, np.ndarray) or frame.ndim not in (2, 3) or frame.size == 0 or min(frame.shape[:2]) < 8:
        return None
    if frame.ndim == 3:
        if frame.shape[2] == 1:
            frame = frame[:, :, 0]
        elif frame.shape[2] in (3, 4):
            frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY if frame.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
        else:
            return None
    if frame.dtype != np.uint8:
        if not np.issubdtype(frame.dtype, np.number):
            return None
        f = np.nan_to_num(frame.astype(np.float32))
        hi = 65535.0 if frame.dtype == np.uint16 else (255.0 if f.max() > 1.0 else 1.0)
        frame = np.clip(f * (255.0 / hi), 0, 255).astype(np.uint8)
    return frame


def detect_markers(detector: cv2.aruco.ArucoDetector, frame, roi=None) -> dict[int, np.ndarray]:
    """Marker id -> 4x2 corners (px, OpenCV order) in a frame; {} for a blank or bad frame.
    roi: (x0, y0, x1, y1) px to search in only (corners still in full-frame pixels).
    A marker id seen twice is dropped (ambiguous)."""
    gray = to_gray(frame)
    if gray is None:
        return {}
    x0 = y0 = 0
    if roi is not None:
        x0, y0 = max(0, int(roi[0])), max(0, int(roi[1]))
        gray = gray[y0:max(y0, int(roi[3])), x0:max(x0, int(roi[2]))]
        if min(gray.shape) < 8:
            return {}
    try:
        corners, ids, _ = detector.detectMarkers(gray)
    except cv2.error:
        return {}
    out: dict[int, np.ndarray] = {}
    dup: set[int] = set()
    if ids is not None:
        for c, i in zip(corners, ids.ravel()):
            i = int(i)
            if i in out:
                dup.add(i)
            out[i] = c.reshape(4, 2).astype(np.float64) + (x0, y0)
    for i in dup:
        out.pop(i, None)
    return out


def _diag_intersection(xy: np.ndarray) -> np.ndarray:
    """Intersection of the diagonals 0-2 and 1-3 of a quad, 2-vector (mean if parallel)."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = xy.tolist()
    dx1, dy1, dx2, dy2 = x2 - x0, y2 - y0, x3 - x1, y3 - y1
    den = dx1 * dy2 - dy1 * dx2
    if abs(den) < 1e-15:
        return xy.mean(axis=0)
    s = ((x1 - x0) * dy2 - (y1 - y0) * dx2) / den
    return np.array([x0 + s * dx1, y0 + s * dy1])


@dataclass
class TargetView:
    """What one frame showed: markers (all ids, px), the target points' normalised image
    coordinates, which were measured or predicted, and the body bearings (None: lost)."""

    markers: dict[int, np.ndarray] = field(default_factory=dict)
    used_ids: tuple = ()
    measured: tuple = ()
    bearings_frd: np.ndarray | None = None
    reason: str = ""
    in_view: tuple = ()    # target markers with every corner EDGE_MARGIN_PX inside the frame


class TargetLocator:
    """Frame -> body bearings of the target points (in config order), or None."""

    def __init__(self, camera: CameraModel, target: MarkerTarget, detector: cv2.aruco.ArucoDetector | None = None):
        self.camera = camera
        self.target = target
        self.detector = detector or make_detector(target.dictionary)
        self._ids = set(int(i) for i in target.ids)
        self._corners_ne = target.marker_corners_ne()
        self._points_ne = np.array([p[:2] for p in target.points_m], dtype=float)
        self._can_predict = target.partial == "homography" and target.planar
        self._R_T = camera.R_body_cam.T   # camera -> body, applied to every frame's bearings

    def locate(self, frame, roi=None) -> TargetView:
        """Detection (in roi only, when given) and the partial-visibility rule."""
        markers = detect_markers(self.detector, frame, roi)
        gray_shape = frame.shape[:2] if isinstance(frame, np.ndarray) and frame.ndim >= 2 else None
        if gray_shape is not None and markers and (gray_shape[1], gray_shape[0]) != (self.camera.width_px, self.camera.height_px):
            return TargetView(markers, reason="frame size differs from the calibration")
        return self.from_markers(markers)

    def from_markers(self, markers: dict[int, np.ndarray]) -> TargetView:
        """Bearings from detected corners (px): the rule of the module docstring."""
        seen = [m for m in sorted(markers) if m in self._ids]
        w, h, e = self.camera.width_px, self.camera.height_px, EDGE_MARGIN_PX
        in_view = tuple(m for m in seen if np.all((markers[m] >= e) & (markers[m] <= (w - 1 - e, h - 1 - e))))
        view = TargetView(markers, tuple(seen), in_view=in_view)
        if not seen:
            view.reason = "no target marker in view"
            return view
        norm = self._normalized(markers, seen)
        n = len(self.target.ids)
        xy = np.full((n, 2), np.nan)
        measured = [False] * n
        for i, mid in enumerate(self.target.ids):
            q = norm.get(int(mid))
            if q is None:
                continue
            c = self.target.corner_of(i)
            xy[i] = _diag_intersection(q) if c == CENTRE else q[c]
            measured[i] = True
        view.measured = tuple(measured)
        if not all(measured):
            if not self._can_predict or len(seen) < max(1, self.target.min_markers):
                view.reason = f"{sum(measured)} of {n} target points in view"
                return view
            src = np.concatenate([self._corners_ne[m] for m in seen])
            dst = np.concatenate([norm[m] for m in seen])
            H, _ = cv2.findHomography(src, dst, 0)
            if H is None or not np.all(np.isfinite(H)):
                view.reason = "degenerate marker corners"
                return view
            miss = [i for i in range(n) if not measured[i]]
            ph = np.concatenate([self._points_ne[miss], np.ones((len(miss), 1))], axis=1) @ H.T
            # a point predicted behind the camera has the other sign of w than the seen ones
            sh = np.concatenate([src, np.ones((src.shape[0], 1))], axis=1) @ H.T
            if np.any(np.sign(ph[:, 2]) != np.sign(sh[0, 2])) or np.any(np.abs(ph[:, 2]) < 1e-12):
                view.reason = "target points predicted behind the camera"
                return view
            xy[miss] = ph[:, :2] / ph[:, 2:3]
        v = np.concatenate([xy, np.ones((n, 1))], axis=1)
        b = (v / np.linalg.norm(v, axis=1, keepdims=True)) @ self._R_T
        if not np.all(np.isfinite(b)):
            view.reason = "non-finite bearings"
            return view
        view.bearings_frd = b
        return view

    def _normalized(self, markers: dict, seen: list) -> dict:
        """Marker id -> its corners' undistorted normalised coordinates (Nx2): every seen
        marker's corners in one camera.normalized call (it treats each point on its own)."""
        cs = [np.asarray(markers[m], dtype=np.float64).reshape(-1, 2) for m in seen]
        xy = self.camera.normalized(np.concatenate(cs))
        out, k = {}, 0
        for m, c in zip(seen, cs):
            out[m] = xy[k:k + len(c)]
            k += len(c)
        return out

    def bearings(self, frame) -> tuple | None:
        """Body bearings as a tuple of 3-tuples (the law's input), or None when lost."""
        b = self.locate(frame).bearings_frd
        return None if b is None else tuple(tuple(float(c) for c in r) for r in b)


def tracking_roi(view: TargetView, shape_hw, margin: float = 0.3, min_margin_px: int = 24):
    """Search window for the next frame: the box of the target's markers grown by `margin` of
    its size (and at least min_margin_px) each way; None unless every target point was
    measured (a marker coming back into view must be searched for in the whole frame)."""
    if view.bearings_frd is None or not view.measured or not all(view.measured):
        return None
    pts = np.concatenate([view.markers[m] for m in view.used_ids])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    grow = np.maximum(margin * (hi - lo), min_margin_px)
    lo, hi = np.floor(lo - grow), np.ceil(hi + grow)
    h, w = shape_hw
    return (max(0, int(lo[0])), max(0, int(lo[1])), min(w, int(hi[0]) + 1), min(h, int(hi[1]) + 1))


def angle_between(a, b) -> float:
    """Angle (rad) between two 3-vectors."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(np.dot(a, b)))
