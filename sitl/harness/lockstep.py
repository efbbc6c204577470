"""The lockstep rig: the product's one flight runner on an in-process vehicle, in memory.

The vehicle is the SITL's `SimVehicle` or anything shaped like it (a wrapper that delays or
damages its bytes): `receive(bytes)`, `advance(dt_s) -> bytes`, `t_s` (s), `truth`
(pos_ned_m, q_wxyz, ...), `crashed`, `pilot_set_mode(name)`, `mode_name`. The product's
pymavlink link talks to it over a MemoryTransport through the wire-fault filter, the runner's
SimClock follows `t_s`, and the injected faults act on that filter and on the vehicle's pilot.

    runner, vehicle_step = lockstep_runner(vehicle, cfg, params, autopilot="px4", bearings=camera)
    result = runner.run_lockstep(vehicle_step, cfg.control.rate_hz, max_time_s)
    result = fly_lockstep(vehicle, cfg, params, autopilot="px4", bearings=lambda truth: ...)
"""

from __future__ import annotations

from typing import Callable

from offboard.config import Config
from offboard.dialect import DIALECTS
from offboard.link.faults import WireFaults
from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from offboard.runtime.clock import SimClock
from offboard.runtime.faults import FaultInjector, FaultSpec
from offboard.runtime.machine import Mission, MissionParams
from offboard.runtime.report import FlightResult, Metrics
from offboard.runtime.runner import FlightRunner
from offboard.types import Observation, Vec3

# which mode a pilot takeover switches to, per autopilot (vehicle-side names): the dialect's
PILOT_MODE = {d.name: min(d.mode_names[d.pilot_mode]) for d in DIALECTS.values()}

BearingsFromTruth = Callable[[object], "tuple[Vec3, ...] | None"]
BearingsFromObservation = Callable[[Observation], "tuple[Vec3, ...] | None"]


def fault_injector(specs, autopilot: str | None, *, wire: WireFaults | None = None,
                   pilot_set_mode: Callable[[str], None] | None = None) -> FaultInjector:
    """The injector for `specs` on a simulated vehicle: wire-level kinds act on `wire` (None
    in real time: then they are refused), a pilot takeover calls pilot_set_mode with the
    autopilot's manual mode (PX4 POSCTL, ArduPilot ALT_HOLD)."""
    return FaultInjector(list(specs), wire=wire, pilot_set_mode=pilot_set_mode,
                         pilot_mode=PILOT_MODE.get(autopilot or "px4", "POSCTL"))


def lockstep_link(vehicle, cfg: Config, wire: WireFaults, recorder=None
                  ) -> "tuple[PymavlinkLink, Callable[[float], float]]":
    """A pymavlink link on an in-memory transport to `vehicle`, through the wire-fault filter.
    Returns (link, vehicle_step) for FlightRunner.run_lockstep."""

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
    # those bytes back unchanged, after parsing every packet a second time. Other vehicles
    # (wrappers that inject garbage) always go through it.
    whole = bool(getattr(type(vehicle), "EMITS_WHOLE_PACKETS", False))

    def vehicle_step(dt_s: float) -> float:
        data = vehicle.advance(dt_s)
        transport.feed(wire.filter_in(data) if wire.active or not whole else data)
        return vehicle.t_s

    return link, vehicle_step


def lockstep_runner(vehicle, cfg: Config, params: MissionParams, *, autopilot: str,
                    bearings: BearingsFromObservation | None, faults=(), recorder=None,
                    law=None, **runner_kw) -> "tuple[FlightRunner, Callable[[float], float]]":
    """The lockstep runner for an in-process vehicle: the link on the wire-fault filter, the
    fault injector (pilot takeover through the vehicle), truth, crash and mode from `vehicle`.
    bearings(obs): the camera, called with each Observation. law: None = the backstepping
    controller, or a baseline (offboard.baselines.factory.make_baseline) flown through the same
    Mission. runner_kw: FlightRunner options (goal_ned_m, confirm_s, linger_s, progress, ...).
    Returns (runner, vehicle_step) for runner.run_lockstep(vehicle_step, rate_hz, max_time_s)."""
    wire = WireFaults()
    link, vehicle_step = lockstep_link(vehicle, cfg, wire, recorder)
    mission = Mission(cfg, link, params, law=law)
    injector = fault_injector(faults, autopilot, wire=wire, pilot_set_mode=vehicle.pilot_set_mode)
    runner = FlightRunner(mission, link, SimClock(vehicle.t_s), bearings=bearings, recorder=recorder,
                          faults=injector, truth=lambda: vehicle.truth,
                          crashed=lambda: bool(getattr(vehicle, "crashed", False)),
                          vehicle_mode=lambda: getattr(vehicle, "mode_name", None),
                          sim_time=lambda: vehicle.t_s, link_name="inprocess", autopilot=autopilot, **runner_kw)
    return runner, vehicle_step


def fly_lockstep(vehicle, cfg: Config, params: MissionParams, *, autopilot: str,
                 bearings: BearingsFromTruth | None = None, camera: BearingsFromObservation | None = None,
                 faults: "list[FaultSpec]" = (), recorder=None, goal_ned_m: Vec3 | None = None,
                 confirm_s: float = 3.0, linger_s: float = 3.0, max_time_s: float = 200.0,
                 progress: Callable[[float, Mission, Metrics], None] | None = None,
                 on_wait: Callable[[str], None] | None = None, law=None) -> FlightResult:
    """Fly one mission against an in-process vehicle in lockstep.

    The camera is one of: bearings(truth), bearings from the TRUE pose (the simulated
    projection camera), or camera(obs), called with each Observation (the camera pipeline,
    `offboard.vision.rendered.rendered_camera`: it needs the telemetry's attitude and times).
    The servo is complete once the error stayed under 5 cm for confirm_s (s; faults pending:
    never early). After the mission ends the sim runs linger_s more (s; link loss: longer) to
    see the vehicle's own behaviour before judging the safe state. law: as lockstep_runner's."""
    if (bearings is None) == (camera is None):
        raise ValueError("fly_lockstep needs exactly one of bearings(truth) and camera(obs)")
    source = camera if camera is not None else (lambda _obs: bearings(vehicle.truth))
    runner, vehicle_step = lockstep_runner(vehicle, cfg, params, autopilot=autopilot, bearings=source,
                                           faults=faults, recorder=recorder, law=law, goal_ned_m=goal_ned_m,
                                           confirm_s=confirm_s, linger_s=linger_s, progress=progress)
    runner.mission.on_wait = on_wait
    return runner.run_lockstep(vehicle_step, cfg.control.rate_hz, max_time_s)
