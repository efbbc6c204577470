"""Vision settings (until the config has a [vision] section) and building the camera and the
marker target from the config, a calibration file and command-line arguments.

Config keys used: camera.mount_rpy_deg (mount), target.points_m (target points),
target.marker_size_m and the nested marker (target.nested_size_m, nested_centre_m).
The rest are `VisionSettings` defaults, overridable by the commands' options.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from offboard.errors import ConfigError
from offboard.vision.calibration import load_calibration
from offboard.vision.camera import CameraModel
from offboard.vision.detect import MarkerTarget


@dataclass(frozen=True)
class VisionSettings:
    """calibration: OpenCV/ROS calibration file (None: the default 640x480, 90 deg HFOV camera,
    or for a frame of another size an ideal 90 deg camera of that size, with a warning).
    dictionary, ids (marker id per target point; empty: 0..n-1), corners (-1 centre, 0..3),
    marker_size_m (None: the config's), partial ("homography" | "hold"), min_markers: see offboard.vision.detect.
    max_age_s: oldest usable target sighting; latency_s: capture-to-delivery of a live camera;
    hfov_deg: the default camera's field of view."""

    calibration: str | None = None
    dictionary: str = "4x4_50"
    ids: tuple = ()
    corners: tuple = ()
    marker_size_m: float | None = None
    partial: str = "homography"
    min_markers: int = 1
    max_age_s: float = 0.4
    latency_s: float = 0.1
    hfov_deg: float = 90.0


def add_vision_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="F", help="controller config (TOML): target points, camera mount")
    p.add_argument("--calibration", metavar="F", help="camera calibration (OpenCV YAML/XML or ROS camera_info YAML)")
    p.add_argument("--dictionary", default="4x4_50", help="marker dictionary (4x4_50, apriltag_36h11, ...; default 4x4_50)")
    p.add_argument("--ids", metavar="I,J,..", help="marker id of each target point, in order (default 0,1,..)")
    p.add_argument("--marker-size", type=float, default=None, metavar="M",
                   help="marker side in m (default: the config's target.marker_size_m, 0.3)")
    p.add_argument("--partial", choices=("homography", "hold"), default="homography",
                   help="missing target points: predict from the seen markers (default) or treat as lost")


def settings_from_args(args) -> VisionSettings:
    ids = ()
    if getattr(args, "ids", None):
        try:
            ids = tuple(int(x) for x in args.ids.split(","))
        except ValueError:
            raise ConfigError(f"--ids must be integers separated by commas, got {args.ids!r}") from None
    return VisionSettings(calibration=getattr(args, "calibration", None), dictionary=args.dictionary, ids=ids,
                          marker_size_m=args.marker_size, partial=args.partial)


def load_cfg(path: str | None):
    from offboard.config import load_config

    return load_config(path) if path else load_config()


def build_target(cfg, s: VisionSettings) -> MarkerTarget:
    return target_from_config(cfg, ids=s.ids, corners=s.corners, marker_size_m=s.marker_size_m,
                              dictionary=s.dictionary, partial=s.partial, min_markers=s.min_markers)


def target_from_config(cfg, ids: tuple = (), corners: tuple = (), marker_size_m: float | None = None,
                       **kw) -> MarkerTarget:
    """The marker target of the config's points (ids: one per point, default 0..n-1; corners:
    default centres), then the nested marker's four corners (the next id, its own size)."""
    t = cfg.target
    pts = tuple(tuple(float(c) for c in p) for p in t.points_m)
    ids = tuple(ids) or tuple(range(len(pts)))
    corners = tuple(corners)
    size = t.marker_size_m if marker_size_m is None else marker_size_m
    inner = t.nested_points_m
    if not inner:
        return MarkerTarget(points_m=pts, ids=ids, corners=corners, marker_size_m=size, **kw)
    nid = max(int(i) for i in ids) + 1
    return MarkerTarget(points_m=pts + tuple(inner), ids=ids + (nid,) * 4,
                        corners=(corners or (-1,) * len(pts)) + (0, 1, 2, 3), marker_size_m=size,
                        sizes_m=((nid, t.nested_size_m),), **kw)


def build_camera(cfg, s: VisionSettings, frame_size: tuple[int, int] | None = None,
                 warn=None) -> CameraModel:
    """The calibrated camera with the config's mount; a frame of another size than the
    calibration is a ConfigError. Without a calibration: the default camera of the frame's size."""
    mount = tuple(float(a) for a in cfg.camera.mount_rpy_deg)
    if s.calibration:
        cam = load_calibration(s.calibration, mount_rpy_deg=mount)
        if frame_size is not None:
            cam.check_size(*frame_size, what="the first frame")
        return cam
    w, h = frame_size or (640, 480)
    if (w, h) != (640, 480) and warn is not None:
        warn(f"no --calibration: assuming an ideal {s.hfov_deg:g} deg camera for {w}x{h} frames (bearings approximate)")
    return CameraModel.from_fov(w, h, s.hfov_deg, mount_rpy_deg=mount)
