"""A lockstep flight on rendered images over a nested pad, held at a desired height that
steps down a schedule (the test's own: the descent of a landing is not this helper's job).

Per servo tick it records the vehicle time, the desired and true height, the law's delta1,
the feature blend sigma, the commanded body rates and thrust, and which markers the newest
frame showed wholly in view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.config import Config
from offboard.runtime.machine import MissionParams
from offboard.vision.render import RenderOptions
from offboard.vision.rendered import ImagesOptions, rendered_camera
from sitl.harness.lockstep import lockstep_runner
from sitl.server import SimVehicle


@dataclass
class NestedTrace:
    t_s: list = field(default_factory=list)
    desired_h_m: list = field(default_factory=list)
    true_h_m: list = field(default_factory=list)
    horizontal_error_m: list = field(default_factory=list)
    delta1: list = field(default_factory=list)
    sigma: list = field(default_factory=list)
    rates: list = field(default_factory=list)
    thrust: list = field(default_factory=list)
    in_view: list = field(default_factory=list)
    no_usable_view: list = field(default_factory=list)
    outcome: str = ""


def height_schedule(t_s: float, heights_m: tuple, hold_s: float, rate_m_s: float) -> float:
    """Desired height (m above the pad) t_s after engagement: hold each height for hold_s,
    move to the next at rate_m_s."""
    h = heights_m[0]
    t = t_s - hold_s
    for nxt in heights_m[1:]:
        if t <= 0.0:
            return h
        move = abs(nxt - h) / rate_m_s
        if t < move:
            return h + (nxt - h) * t / move
        t -= move + hold_s
        h = nxt
    return h


def fly_nested(cfg: Config, autopilot: str, heights_m: tuple, *, hold_s: float = 6.0, rate_m_s: float = 0.15,
               start=(0.8, -0.6, -2.5), corner_noise_px: float = 1.0, latency_s: float = 0.1,
               options: RenderOptions = RenderOptions(noise_gray=4.0, blur_px=0.6), seed: int = 0) -> NestedTrace:
    """Fly cfg (with a nested marker) on images, the desired height following height_schedule."""
    v = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(start[0], start[1], 0.0))
    cam = rendered_camera(cfg, lambda: v.truth, ImagesOptions(latency_s=latency_s, corner_noise_px=corner_noise_px,
                                                              render=options, seed=seed))
    total = hold_s * len(heights_m) + sum(abs(a - b) for a, b in zip(heights_m, heights_m[1:])) / rate_m_s
    params = MissionParams(takeoff_alt_m=-start[2], servo_duration_s=total, handback_watch_s=0.5)
    runner, vehicle_step = lockstep_runner(v, cfg, params, autopilot=autopilot, bearings=cam,
                                           goal_ned_m=tuple(cfg.desired.position_m), confirm_s=math.inf, linger_s=0.5)
    mission = runner.mission
    tr = NestedTrace()
    eng = {"t": None}

    def on_tick(t: float, tick, _obs) -> None:
        if mission.state != "servo" or mission.controller is None or tick.status is None:
            return
        if eng["t"] is None:
            eng["t"] = t
        h = height_schedule(t - eng["t"], heights_m, hold_s, rate_m_s)
        mission.controller.nested.set_desired((0.0, 0.0, -h))   # for the next step
        st, cmd = tick.status, tick.command
        pos = v.truth.pos_ned_m
        tr.t_s.append(st.t_s)
        tr.desired_h_m.append(h)
        tr.true_h_m.append(-pos[2])
        tr.horizontal_error_m.append(math.hypot(pos[0], pos[1]))
        tr.delta1.append(tuple(st.delta1))
        tr.sigma.append(st.extra.get("feature_blend", math.nan))
        tr.rates.append(tuple(cmd.rate_frd_rad_s) if cmd is not None else (math.nan,) * 3)
        tr.thrust.append(cmd.thrust_norm if cmd is not None else math.nan)
        view = cam.last_view
        tr.in_view.append(tuple(view.in_view) if view is not None else ())
        tr.no_usable_view.append(cam.no_usable_view)

    runner.driver.on_tick = on_tick
    res = runner.run_lockstep(vehicle_step, cfg.control.rate_hz, total + 40.0)
    tr.outcome = res.outcome
    return tr
