"""A lockstep flight on rendered images: render -> detect -> bearings -> law -> MAVLink.

`fly_on_images(cfg, autopilot, ...)` flies one mission on the in-process SITL with the
camera pipeline (offboard.vision.pipeline.ImageBearings) fed by `RenderedFrames` (30 Hz,
100 ms latency by default) rendering from the vehicle's true pose, flown by the one flight
runner (offboard.runtime.runner.FlightRunner, lockstep). The servo completes once the TRUE
camera position stayed within 5 cm of the goal for confirm_s. `sim --camera images` flies the
same pipeline through `sitl.harness.lockstep.fly_lockstep(camera=...)`. For tests, benches and
as the pattern to copy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.config import Config
from offboard.runtime.machine import MissionParams
from offboard.vision.camera import CameraModel, default_camera
from offboard.vision.detect import MarkerTarget
from offboard.vision.render import RenderOptions
from offboard.vision.rendered import ImagesOptions, rendered_camera
from sitl.harness.lockstep import lockstep_runner
from sitl.server import SimVehicle

STANDARD_START = (1.5, -1.0, -3.0)
TAIL_S = 0.5   # fly_on_images: sim time flown after the mission ended (s)


@dataclass
class ImageFlight:
    """One fly_on_images flight. outcome: the runner's verdict ('converged' | 'timeout' |
    'crashed' | 'hold:<kind>' | 'aborted:<reason>'); errors: |true position - goal| (m, NED)
    in servo, final and smallest; times in s (sim: vehicle time at the end); frame counts of
    the camera pipeline; failsafes: (s since engagement, kind, message)."""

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
    frames_partial: int = 0                      # frames that showed the target partly


def fly_on_images(cfg: Config, autopilot: str, start=STANDARD_START, *, camera: CameraModel | None = None,
                  target: MarkerTarget | None = None, options: RenderOptions = RenderOptions(),
                  rate_hz: float = 30.0, latency_s: float = 0.1, corner_noise_px: float = 0.0,
                  compensate: bool = True, translate: bool = True, duration_s: float = 30.0, confirm_s: float = 2.0,
                  seed: int = 0, camera_stop_at_s: float | None = None, extra_markers: tuple = (),
                  **vehicle_overrides) -> ImageFlight:
    """Take off at (N, E) to -D, servo on rendered images for up to duration_s, hand back.

    The one flight runner (FlightRunner.run_lockstep) flies it; the servo completes once the
    TRUE error stayed under 5 cm for confirm_s (s). camera_stop_at_s: the camera stops
    delivering this long after servo engagement (s); the servo then never completes early, the
    flight ends in the target-lost hold. The run ends TAIL_S after the mission, or at
    duration_s + 40 s of sim time (then the runner hands back first)."""
    goal = tuple(float(c) for c in cfg.desired.position_m)
    v = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(start[0], start[1], 0.0), **vehicle_overrides)
    opts = ImagesOptions(frame_rate_hz=rate_hz, latency_s=latency_s, corner_noise_px=corner_noise_px, render=options,
                         seed=seed)
    bearings = rendered_camera(cfg, lambda: v.truth, opts, camera=camera or default_camera(cfg.camera.mount_rpy_deg),
                               target=target, extra_markers=extra_markers, compensate=compensate, translate=translate)
    frames = bearings.frames
    # the run ends 0.5 s after the mission: these flights judge the servo, not the hold after it
    params = MissionParams(takeoff_alt_m=-start[2], servo_duration_s=duration_s, handback_watch_s=TAIL_S)
    runner, vehicle_step = lockstep_runner(
        v, cfg, params, autopilot=autopilot, bearings=bearings, goal_ned_m=goal,
        confirm_s=math.inf if camera_stop_at_s is not None else confirm_s, linger_s=TAIL_S)
    mission = runner.mission
    st = {"eng": None, "min": math.inf, "next_trace": 0.0}
    trace: list = []

    def on_tick(t: float, _tick, _obs) -> None:
        """After each mission step, before the runner judges it: the camera stop and the
        10 Hz trace of the true error while in servo."""
        if mission.engaged_s is not None and st["eng"] is None:
            st["eng"] = t
            if camera_stop_at_s is not None:
                frames.stop_at_s = t + camera_stop_at_s
        if mission.state == "servo":
            e = math.dist(v.truth.pos_ned_m, goal)
            st["min"] = min(st["min"], e)
            if t >= st["next_trace"]:
                trace.append((round(t - st["eng"], 2), round(e, 4), mission.last_obs is not None
                              and mission.last_obs.bearings_frd is not None))
                st["next_trace"] = t + 0.1

    runner.driver.on_tick = on_tick
    res = runner.run_lockstep(vehicle_step, cfg.control.rate_hz, duration_s + 40.0)
    return ImageFlight(res.outcome, mission.message, runner.metrics.final_error_m, st["min"], v.t_s,
                       res.summary["wall_time_s"], frames.rendered, bearings.frames_used, bearings.frames_lost,
                       bearings.ticks_coasted, [(round(f.t_s, 2), f.kind, f.message) for f in mission.failsafes],
                       trace, bearings.frames_partial)
