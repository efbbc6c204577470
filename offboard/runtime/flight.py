"""`fly_realtime`: one mission in wall time over any link, the Mission and the FlightRunner put
together as `offboard fly` flies them (MonotonicClock, the stop signals, the JSON summary).

A lockstep flight on an in-process vehicle is the simulator harness's (sitl/harness/lockstep.py):
the product knows no simulator.
"""

from __future__ import annotations

import time
from typing import Callable

from offboard.config import Config
from offboard.link.base import VehicleLink
from offboard.runtime.clock import MonotonicClock, as_clock
from offboard.runtime.faults import FaultInjector
from offboard.runtime.machine import Mission, MissionParams
from offboard.runtime.report import FlightResult, Metrics
from offboard.runtime.runner import FlightRunner
from offboard.types import Observation, Quat, Vec3


def fly_realtime(link: VehicleLink, cfg: Config, params: MissionParams, *, autopilot: str | None,
                 bearings: Callable[[Observation], "tuple[Vec3, ...] | None"],
                 truth: Callable[[], "tuple[Vec3, Quat] | None"] | None, recorder=None,
                 goal_ned_m: Vec3 | None = None, confirm_s: float = 3.0, linger_s: float = 1.0,
                 max_time_s: float = 120.0, link_name: str = "udp", clock: Callable[[], float] = time.monotonic,
                 progress: Callable[[float, Mission, Metrics], None] | None = None,
                 faults: FaultInjector | None = None, crashed: Callable[[], bool] | None = None,
                 truth_label: "str | Callable[[], str]" = "sim-truth",
                 on_wait: Callable[[str], None] | None = None, law=None) -> FlightResult:
    """Fly one mission in wall time. truth() -> (pos_ned_m, q_wxyz) of the vehicle (a
    simulator's truth, or a stand-in such as the anchored camera position: say which with
    truth_label); None: the link's own `truth` when it has one. faults: injected faults (their
    wire-level kinds need the lockstep transport); crashed(): a simulator's crash flag.
    on_wait(text): what the ready phase waits for, each time it changes (print it). law: None =
    the backstepping controller, or a baseline (offboard.baselines.factory.make_baseline)."""
    mission = Mission(cfg, link, params, law=law)
    mission.on_wait = on_wait
    c = MonotonicClock() if clock is time.monotonic else as_clock(clock)
    runner = FlightRunner(mission, link, c, bearings=bearings, recorder=recorder, faults=faults, truth=truth,
                          truth_label=truth_label, goal_ned_m=goal_ned_m, confirm_s=confirm_s, linger_s=linger_s,
                          progress=progress, crashed=crashed, link_name=link_name, autopilot=autopilot)
    return runner.run_realtime(cfg.control.rate_hz, max_time_s)
