"""One simulated mission on a calibrated SITL flavour, in lockstep, for tests and tools.

Wraps sitl.harness.lockstep.fly_lockstep with the simulated camera and records the true
position at the last servo tick (the error the servo left, before the autopilot's own hold
takes over at hand-back).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.config import Config
from offboard.types import Vec3
from sitl.camera import SimCamera
from sitl.server import SimVehicle

# The grid of starts: 1-2.5 m lateral, 0.5-1.5 m above and below the 2 m goal, directions
# spread over the circle (lateral m, height above the goal m, bearing rad). Low starts keep
# the lateral offset small enough for the target to be in the camera's view at engagement.
GRID_STARTS = [(lat * math.cos(a), lat * math.sin(a), -2.0 - dh) for lat, dh, a in [
    (1.0, 0.5, 0.3), (1.0, -0.5, 2.0), (1.5, 1.0, 4.0), (1.5, -0.5, 1.0), (2.0, 1.5, 5.5),
    (2.0, 0.5, 2.5), (2.5, 1.5, 0.8), (2.5, 1.0, 3.5), (1.0, -1.0, 4.7), (1.25, -1.5, 1.6),
    (2.0, -0.5, 5.0), (1.0, 1.5, 3.0)]]
STANDARD_START: Vec3 = (1.5, -1.0, -3.0)


@dataclass
class MissionResult:
    summary: dict
    servo_end_pos_ned_m: Vec3 | None
    goal_ned_m: Vec3

    @property
    def height_error_m(self) -> float | None:
        p = self.servo_end_pos_ned_m
        return None if p is None else p[2] - self.goal_ned_m[2]


def fly_mission(cfg: Config, autopilot: str, start: Vec3 = STANDARD_START, duration_s: float = 30.0,
                seed: int = 0, hover_error: float = 0.0, watch_s: float = 3.0, camera: str = "points",
                law=None, **vehicle_overrides) -> MissionResult:
    """Take off from (N, E) on the ground to -D, servo for up to duration_s, hand back, then
    watch the vehicle watch_s more (the hand-back's hold; 0 when a test is not about it).
    camera: "points" (the target points projected from the true pose) or "images" (rendered
    frames -> detect -> bearings, as `offboard sim --camera images --pixel-noise 1`). law: a
    baseline (offboard.baselines.factory.make_baseline) instead of this law (None)."""
    from sitl.harness.lockstep import fly_lockstep
    from offboard.runtime.machine import MissionParams

    v = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(start[0], start[1], 0.0), hover_error=hover_error,
                   **vehicle_overrides)
    if camera == "images":
        source = {"camera": images_camera(cfg, lambda: v.truth, seed)}
    elif camera == "points":
        cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad,
                        seed=seed)
        source = {"bearings": lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz)}
    else:
        raise ValueError(f"camera must be points or images, got {camera!r}")
    last: dict = {"pos": None}

    def progress(t, mission, metrics):
        if mission.state == "servo":
            last["pos"] = v.truth.pos_ned_m

    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=-start[2], servo_duration_s=duration_s,
                                           handback_watch_s=watch_s),
                     autopilot=autopilot, max_time_s=duration_s + 60.0, progress=progress, linger_s=watch_s,
                     law=law, **source)
    return MissionResult(r.summary, last["pos"], tuple(cfg.desired.position_m))


def images_camera(cfg: Config, truth, seed: int = 0):
    """The camera pipeline of `offboard sim --camera images --pixel-noise 1` on frames rendered
    from truth(): 30 Hz, 100 ms latency, 1 px of corner noise, a little image noise and blur."""
    from offboard.vision.render import RenderOptions
    from offboard.vision.rendered import ImagesOptions, rendered_camera
    from sitl.harness.render_loop import default_camera

    opts = ImagesOptions(corner_noise_px=1.0, render=RenderOptions(noise_gray=4.0, blur_px=0.6, seed=seed + 1), seed=seed)
    return rendered_camera(cfg, truth, opts, camera=default_camera(cfg.camera.mount_rpy_deg))


def fly_servo_rates(cfg: Config, start_ned_m: Vec3, servo_s: float, autopilot: str = "px4", seed: int = 0,
                    **vehicle_overrides) -> dict:
    """Fly `cfg` on a flavour from start_ned_m (N, E on the ground, take off to -D) with bearings
    from the SITL's truth, for servo_s s of servo that is never ended early; record the true body
    rates (rad/s FRD), the truth error (m), the thrust sent and the controller's hover throttle
    (normalised) on every servo tick after engagement.
    Returns {'t': [s since engagement], 'p', 'q', 'e', 'thrust', 'hover': [...], 'summary': {...}}."""
    from sitl.harness.lockstep import fly_lockstep
    from offboard.runtime.machine import MissionParams

    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad, seed=seed)
    v = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(start_ned_m[0], start_ned_m[1], 0.0), **vehicle_overrides)
    rec: dict = {"t": [], "p": [], "q": [], "e": [], "thrust": [], "hover": []}

    def progress(t, mission, metrics):
        if mission.state == "servo":
            r = v.truth.rate_frd_rad_s
            rec["t"].append(t)
            rec["p"].append(r[0])
            rec["q"].append(r[1])
            rec["e"].append(metrics.error_m)
            cmd, ctl = getattr(mission, "last_cmd", None), getattr(mission, "controller", None)
            rec["thrust"].append(cmd.thrust_norm if cmd is not None else math.nan)
            rec["hover"].append(ctl.estimator.hover_norm if ctl is not None else math.nan)

    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=-start_ned_m[2], servo_duration_s=servo_s),
                     autopilot=autopilot, bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz),
                     max_time_s=servo_s + 60.0, confirm_s=1e9, progress=progress)
    t0 = rec["t"][0] if rec["t"] else 0.0
    rec["t"] = [t - t0 for t in rec["t"]]
    rec["summary"] = r.summary
    return rec


def fly_landing(cfg: Config, autopilot: str, start: Vec3 = STANDARD_START, seed: int = 0, hover_error: float = 0.0,
                duration_s: float = 40.0, faults=(), **vehicle_overrides) -> dict:
    """Take off from (N, E) on the ground to -D, servo, land on the target (MissionParams.land)
    with the points camera; the flight's JSON summary (touchdown_error_m, touchdown_speed_m_s,
    bounced, disarmed: judged by the SITL's truth). duration_s bounds the servo before the
    descent; faults: FaultSpecs (offboard.runtime.faults.parse_fault)."""
    from sitl.harness.lockstep import fly_lockstep
    from offboard.runtime.machine import MissionParams

    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad, seed=seed)
    v = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(start[0], start[1], 0.0), hover_error=hover_error,
                   **vehicle_overrides)
    r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=-start[2], servo_duration_s=duration_s, land=True),
                     autopilot=autopilot, bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz),
                     faults=list(faults), max_time_s=duration_s + 120.0, linger_s=1.0)
    return r.summary
