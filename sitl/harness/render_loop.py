"""A lockstep flight on rendered images: render -> detect -> bearings -> law -> MAVLink.

`fly_on_images(cfg, autopilot, ...)` flies one mission on the in-process SITL with the
camera pipeline (offboard.vision.pipeline.ImageBearings) fed by `RenderedFrames` (30 Hz,
100 ms latency by default) rendering from the vehicle's true pose. The servo completes once
the TRUE camera position stayed within 5 cm of the goal for confirm_s. For tests, benches and
as the pattern `sim --camera images` wires.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from offboard.config import Config
from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from offboard.runtime.loop import Driver, run_lockstep
from offboard.runtime.machine import Mission, MissionParams
from offboard.vision.camera import CameraModel, default_camera
from offboard.vision.detect import MarkerTarget
from offboard.vision.pipeline import ImageBearings
from sitl.harness.render import RenderOptions, target_renderer
from sitl.harness.render_source import RenderedFrames
from sitl.server import SimVehicle

STANDARD_START = (1.5, -1.0, -3.0)
TOL_M = 0.05


def target_for(cfg: Config, **kw) -> MarkerTarget:
    """The default marker target on the config's target points (ids 0..n-1, centres)."""
    pts = tuple(tuple(float(c) for c in p) for p in cfg.target.points_m)
    return MarkerTarget(points_m=pts, ids=tuple(range(len(pts))), **kw)


def rendered_camera(cfg: Config, truth, *, camera: CameraModel | None = None, target: MarkerTarget | None = None,
                    options: RenderOptions = RenderOptions(), rate_hz: float = 30.0, latency_s: float = 0.1,
                    target_ned_m=(0.0, 0.0, 0.0), extra_markers: tuple = (), seed: int = 0,
                    **bearing_kw) -> ImageBearings:
    """The bearing source of `--camera images`: ImageBearings on frames rendered from truth()
    (in process: `lambda: vehicle.truth`; an external SITL: `lambda: link.truth`), default
    camera 640x480 90 deg HFOV with the config's mount, the target on the config's points.
    bearing_kw: ImageBearings options (max_age_s, default latency + 0.3 s; corner_noise_px,
    compensate, track)."""
    bearing_kw.setdefault("max_age_s", latency_s + 0.3)
    camera = camera or default_camera(cfg.camera.mount_rpy_deg)
    target = target or target_for(cfg)
    renderer = target_renderer(camera, target, target_ned_m, options, extra_markers, seed=seed)
    frames = RenderedFrames(renderer, truth, rate_hz, latency_s)
    return ImageBearings(camera, target, frames, seed=seed, **bearing_kw)


@dataclass
class ImageFlight:
    outcome: str
    message: str
    final_error_m: float | None
    min_error_m: float
    sim_time_s: float
    wall_time_s: float
    frames_rendered: int
    frames_used: int
    frames_lost: int
    ticks_coasted: int
    failsafes: list = field(default_factory=list)
    trace: list = field(default_factory=list)   # (t_s, true error m, target seen) at 10 Hz in servo


def fly_on_images(cfg: Config, autopilot: str, start=STANDARD_START, *, camera: CameraModel | None = None,
                  target: MarkerTarget | None = None, options: RenderOptions = RenderOptions(),
                  rate_hz: float = 30.0, latency_s: float = 0.1, corner_noise_px: float = 0.0,
                  compensate: bool = True, translate: bool = True, duration_s: float = 30.0, confirm_s: float = 2.0, seed: int = 0,
                  camera_stop_at_s: float | None = None, extra_markers: tuple = (),
                  **vehicle_overrides) -> ImageFlight:
    """Take off at (N, E) to -D, servo on rendered images for up to duration_s, hand back.
    camera_stop_at_s: the camera stops delivering this long after servo engagement."""
    goal = tuple(float(c) for c in cfg.desired.position_m)
    v = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(start[0], start[1], 0.0), **vehicle_overrides)
    bearings = rendered_camera(cfg, lambda: v.truth, camera=camera, target=target, options=options, rate_hz=rate_hz,
                               latency_s=latency_s, extra_markers=extra_markers, seed=seed,
                               corner_noise_px=corner_noise_px, compensate=compensate, translate=translate)
    frames = bearings.frames
    transport = MemoryTransport(v.receive)
    link = PymavlinkLink(transport, vel_max_age_s=cfg.safety.telemetry_timeout_s)
    mission = Mission(cfg, link, MissionParams(takeoff_alt_m=-start[2], servo_duration_s=duration_s))
    driver = Driver(mission, link, bearings)
    st = {"eng": None, "below": None, "err": None, "min": math.inf, "done": None, "next_trace": 0.0}
    trace: list = []

    def after_tick(t: float) -> bool:
        if mission.engaged_s is not None and st["eng"] is None:
            st["eng"] = t
            if camera_stop_at_s is not None:
                frames.stop_at_s = t + camera_stop_at_s
        if mission.state == "servo":
            tr = v.truth
            e = math.dist(tr.pos_ned_m, goal)
            st["err"], st["min"] = e, min(st["min"], e)
            if t >= st["next_trace"]:
                trace.append((round(t - st["eng"], 2), round(e, 4), mission.last_obs is not None
                              and mission.last_obs.bearings_frd is not None))
                st["next_trace"] = t + 0.1
            if e < TOL_M:
                st["below"] = t if st["below"] is None else st["below"]
                if t - st["below"] >= confirm_s and camera_stop_at_s is None:
                    mission.complete()
            else:
                st["below"] = None
        if v.crashed:
            return True
        if mission.finished:
            st["done"] = t if st["done"] is None else st["done"]
            return t - st["done"] >= 0.5
        return False

    wall0 = time.perf_counter()
    run_lockstep(v, transport.feed, driver, cfg.control.rate_hz, duration_s + 40.0, after_tick)
    wall = time.perf_counter() - wall0
    if not mission.finished:
        mission.stop("time-limit")
    outcome = "crashed" if v.crashed else (mission.outcome or "aborted:time-limit")
    if outcome == "done":
        outcome = "converged" if st["err"] is not None and st["err"] < TOL_M else "timeout"
    return ImageFlight(outcome, mission.message, st["err"], st["min"], v.t_s, wall, frames.rendered,
                       bearings.frames_used, bearings.frames_lost, bearings.ticks_coasted,
                       [(round(f.t_s, 2), f.kind, f.message) for f in mission.failsafes], trace)
