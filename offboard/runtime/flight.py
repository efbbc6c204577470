"""The historic entry points, as thin wrappers over the one runner (runner.py):
`fly_lockstep` (an in-process vehicle, SimClock) and `fly_realtime` (any link, MonotonicClock).

Vehicles are duck-typed (this package never imports sitl/): a lockstep vehicle has
`receive(bytes)`, `advance(dt) -> bytes`, `t_s`, `truth` (pos_ned_m, q_wxyz, ...), `crashed`,
`pilot_set_mode(name)`, `mode_name`.

New code: build a Mission and a FlightRunner directly (see runner.py).
"""

from __future__ import annotations

import time
from typing import Callable

from offboard.config import Config
from offboard.link.base import VehicleLink
from offboard.runtime.clock import MonotonicClock, SimClock, as_clock
from offboard.runtime.faults import FAULT_OUTCOMES, FaultInjector, FaultSpec, parse_fault
from offboard.runtime.machine import Mission, MissionParams
from offboard.runtime.report import SETTLE_TOL_M, FlightResult, Metrics, tilt_deg
from offboard.runtime.runner import FlightRunner
from offboard.types import Observation, Quat, Vec3

__all__ = ["fly_lockstep", "fly_realtime", "parse_fault", "FaultSpec", "FAULT_OUTCOMES", "FlightResult",
           "Metrics", "SETTLE_TOL_M", "tilt_deg", "PILOT_MODE"]

# which pilot mode a takeover switches to, per autopilot (vehicle-side names)
PILOT_MODE = {"px4": "POSCTL", "ardupilot": "ALT_HOLD"}


def lockstep_link(vehicle, cfg: Config, wire, recorder=None):
    """A pymavlink link on an in-memory transport to `vehicle`, through the wire-fault filter.
    Returns (link, vehicle_step) for FlightRunner.run_lockstep."""
    from offboard.link.pymavlink_link import PymavlinkLink
    from offboard.link.transport import MemoryTransport

    def to_vehicle(b: bytes) -> None:
        b = wire.filter_out(b)
        if b:
            vehicle.receive(b)

    transport = MemoryTransport(to_vehicle)
    link = PymavlinkLink(transport, vel_max_age_s=cfg.safety.telemetry_timeout_s,
                         on_rx=getattr(recorder, "mavlink_in", None) and (lambda t, b: recorder.mavlink_in(t, b)),
                         on_tx=getattr(recorder, "mavlink_out", None) and (lambda t, b: recorder.mavlink_out(t, b)))

    # A vehicle whose class says its output is whole, valid MAVLink packets (the SITL's
    # SimVehicle) needs the wire filter only while a fault is on: without one the filter gives
    # those bytes back unchanged, after parsing every packet a second time (a third of a
    # lockstep flight's CPU). Other vehicles (wrappers that inject garbage) always go through.
    whole = bool(getattr(type(vehicle), "EMITS_WHOLE_PACKETS", False))

    def vehicle_step(dt_s: float) -> float:
        data = vehicle.advance(dt_s)
        transport.feed(wire.filter_in(data) if wire.active or not whole else data)
        return vehicle.t_s

    return link, vehicle_step


def fly_lockstep(vehicle, cfg: Config, params: MissionParams, *, autopilot: str,
                 bearings: Callable[[object], "tuple[Vec3, ...] | None"],
                 faults: list[FaultSpec] = (), recorder=None, goal_ned_m: Vec3 | None = None,
                 confirm_s: float = 3.0, linger_s: float = 3.0, max_time_s: float = 200.0,
                 progress: Callable[[float, Mission, Metrics], None] | None = None,
                 on_wait: Callable[[str], None] | None = None, law=None) -> FlightResult:
    """Fly one mission against an in-process vehicle in lockstep.

    bearings(truth) -> bearings from the TRUE pose (the simulated camera). The servo is
    completed once the error stayed under 5 cm for confirm_s (faults pending: never early).
    After the mission ends the sim runs linger_s more (link loss: longer) to see the vehicle's
    own behaviour before judging the safe state. law: None = the backstepping controller, or a
    baseline (offboard.baselines.factory.make_baseline) flown through the same Mission."""
    from offboard.link.faults import WireFaults

    wire = WireFaults()
    link, vehicle_step = lockstep_link(vehicle, cfg, wire, recorder)
    mission = Mission(cfg, link, params, law=law)
    mission.on_wait = on_wait
    injector = FaultInjector(faults, wire=wire, pilot_set_mode=vehicle.pilot_set_mode,
                             pilot_mode=PILOT_MODE.get(autopilot, "POSCTL"))
    runner = FlightRunner(mission, link, SimClock(vehicle.t_s), bearings=lambda obs: bearings(vehicle.truth),
                          recorder=recorder, faults=injector, truth=lambda: vehicle.truth, goal_ned_m=goal_ned_m,
                          confirm_s=confirm_s, linger_s=linger_s, progress=progress,
                          crashed=lambda: bool(getattr(vehicle, "crashed", False)),
                          vehicle_mode=lambda: getattr(vehicle, "mode_name", None),
                          sim_time=lambda: vehicle.t_s, link_name="inprocess", autopilot=autopilot)
    return runner.run_lockstep(vehicle_step, cfg.control.rate_hz, max_time_s)


def fly_realtime(link: VehicleLink, cfg: Config, params: MissionParams, *, autopilot: str | None,
                 bearings: Callable[[Observation], "tuple[Vec3, ...] | None"],
                 truth: Callable[[], "tuple[Vec3, Quat] | None"], recorder=None, goal_ned_m: Vec3 | None = None,
                 confirm_s: float = 3.0, linger_s: float = 1.0, max_time_s: float = 120.0,
                 link_name: str = "udp", clock: Callable[[], float] = time.monotonic,
                 progress: Callable[[float, Mission, Metrics], None] | None = None,
                 faults: list[FaultSpec] = (), pilot_set_mode: Callable[[str], None] | None = None,
                 crashed: Callable[[], bool] = lambda: False,
                 truth_label: "str | Callable[[], str]" = "sim-truth",
                 on_wait: Callable[[str], None] | None = None, law=None) -> FlightResult:
    """Fly one mission in wall time. truth() -> (pos_ned_m, q_wxyz) of the vehicle (the sim's
    truth, or a stand-in such as the anchored camera position: say which with truth_label).
    Faults here: target-loss and pilot-takeover only (the wire-level ones need the lockstep
    transport). truth=None: the link's own `truth` (contract 4) when it has one.
    on_wait(text): what the ready phase waits for, each time it changes (print it). law: as
    fly_lockstep's."""
    injector = FaultInjector(faults, wire=None, pilot_set_mode=pilot_set_mode,
                             pilot_mode=PILOT_MODE.get(autopilot or "px4", "POSCTL"))
    mission = Mission(cfg, link, params, law=law)
    mission.on_wait = on_wait
    c = MonotonicClock() if clock is time.monotonic else as_clock(clock)
    runner = FlightRunner(mission, link, c, bearings=bearings, recorder=recorder, faults=injector, truth=truth,
                          truth_label=truth_label, goal_ned_m=goal_ned_m, confirm_s=confirm_s, linger_s=linger_s,
                          progress=progress, crashed=crashed, link_name=link_name, autopilot=autopilot)
    return runner.run_realtime(cfg.control.rate_hz, max_time_s)
