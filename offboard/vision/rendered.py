"""`--camera images`: the whole camera pipeline (render -> detect -> bearings) on frames
rendered from a TRUE pose, as the bearing source of a flight.

    cam = rendered_camera(cfg, truth, ImagesOptions(latency_s=0.1, corner_noise_px=1.0))
    runner = FlightRunner(..., bearings=cam)     # called with each Observation

truth() -> an object with pos_ned_m (local NED, m) and q_wxyz (body FRD -> NED), optionally
rate_frd_rad_s, or None: `lambda: vehicle.truth` in process, `lambda: link.truth` (the
TruthSample an external SITL's HIL_STATE_QUATERNION / SIM_STATE gives) for
`offboard fly`. The camera is the calibration file's (with the config's mount) or the default
640x480, 90 deg HFOV one; the target is the config's points as markers 0..n-1 at target_ned_m.
The pipeline's frame times are on the driving clock (ImageBearings maps the telemetry onto it).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Callable

from offboard.errors import ConfigError
from offboard.vision.camera import CameraModel, default_camera
from offboard.vision.detect import MarkerTarget
from offboard.vision.pipeline import ImageBearings
from offboard.vision.render import RenderOptions, target_renderer
from offboard.vision.render_source import RenderedFrames
from offboard.vision.settings import target_from_config


@dataclass(frozen=True)
class ImagesOptions:
    """frame_rate_hz: exposures per second; latency_s: exposure to delivery; corner_noise_px:
    Gaussian noise (1 sigma, px) on every detected corner; calibration: a calibration file
    (None: the default camera); render: the image's blur / noise / exposure options;
    max_age_s: the oldest usable sighting (None: latency + 0.3 s)."""

    frame_rate_hz: float = 30.0
    latency_s: float = 0.1
    corner_noise_px: float = 0.0
    calibration: str | None = None
    render: RenderOptions = RenderOptions()
    max_age_s: float | None = None
    seed: int = 0


def add_images_arguments(p: argparse.ArgumentParser, with_calibration: bool = True) -> None:
    """--pixel-noise, --latency-ms, --frame-rate, --calibration (for --camera images)."""
    p.add_argument("--pixel-noise", type=float, default=0.0, metavar="PX",
                   help="--camera images: Gaussian noise on every detected corner (px, 1 sigma; default 0)")
    p.add_argument("--latency-ms", type=float, default=100.0, metavar="MS",
                   help="--camera images: exposure-to-bearings latency of the camera (ms, default 100)")
    p.add_argument("--frame-rate", type=float, default=30.0, metavar="HZ",
                   help="--camera images: frames per second (default 30)")
    if with_calibration:
        p.add_argument("--calibration", metavar="F",
                       help="--camera images: camera calibration (OpenCV YAML/XML or ROS camera_info YAML; "
                            "default: 640x480, 90 deg HFOV)")


def images_options(args, seed: int = 0) -> ImagesOptions:
    """ImagesOptions from the command's arguments (ConfigError on a bad value)."""
    if not args.frame_rate > 0 or args.frame_rate > 1000:
        raise ConfigError(f"--frame-rate must be within (0, 1000] Hz, got {args.frame_rate:g}")
    if not 0 <= args.latency_ms <= 2000:
        raise ConfigError(f"--latency-ms must be within [0, 2000] ms, got {args.latency_ms:g}")
    if not 0 <= args.pixel_noise <= 50:
        raise ConfigError(f"--pixel-noise must be within [0, 50] px, got {args.pixel_noise:g}")
    return ImagesOptions(frame_rate_hz=args.frame_rate, latency_s=args.latency_ms / 1000.0,
                         corner_noise_px=args.pixel_noise, calibration=getattr(args, "calibration", None),
                         seed=seed)


def camera_for(cfg, calibration: str | None) -> CameraModel:
    """The calibrated camera (a file that cannot be read: ConfigError naming it) with the
    config's mount, or the default camera with it."""
    mount = tuple(float(a) for a in cfg.camera.mount_rpy_deg)
    if calibration:
        from offboard.vision.calibration import load_calibration

        return load_calibration(calibration, mount_rpy_deg=mount)
    return default_camera(mount)


def rendered_camera(cfg, truth: Callable[[], object], opts: ImagesOptions = ImagesOptions(), *,
                    camera: CameraModel | None = None, target: MarkerTarget | None = None,
                    target_ned_m=(0.0, 0.0, 0.0), extra_markers: tuple = (), **bearing_kw) -> ImageBearings:
    """ImageBearings on RenderedFrames rendered from truth() (see the module docstring).
    bearing_kw: further ImageBearings options (compensate, translate, track)."""
    camera = camera or camera_for(cfg, opts.calibration)
    target = target or target_from_config(cfg)
    renderer = target_renderer(camera, target, target_ned_m, opts.render, extra_markers, seed=opts.seed)
    frames = RenderedFrames(renderer, truth, opts.frame_rate_hz, opts.latency_s)
    max_age = opts.max_age_s if opts.max_age_s is not None else opts.latency_s + 0.3
    cam = ImageBearings(camera, target, frames, seed=opts.seed, max_age_s=max_age,
                        corner_noise_px=opts.corner_noise_px, **bearing_kw)

    def stamp(tr, now_s: float) -> float:
        # a truth sample with its own vehicle time (an external SITL's): that time, on the
        # pipeline's driving clock; the in-process truth is of now
        t = getattr(tr, "t_s", None)
        return now_s if t is None or not math.isfinite(t) else t + cam.history.shift_s
    frames.stamp = stamp
    return cam


def images_summary(cam: ImageBearings | None) -> dict | None:
    """The camera pipeline's counters for a flight's JSON summary (None: no pipeline)."""
    if cam is None:
        return None
    return {"frames_rendered": cam.frames.rendered, "frames_used": cam.frames_used, "frames_lost": cam.frames_lost,
            "ticks_coasted": cam.ticks_coasted, "errors": cam.errors, "full_searches": cam.full_searches}
