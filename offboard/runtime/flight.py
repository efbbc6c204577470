"""One complete flight, with faults, metrics and the JSON summary: shared by `offboard sim`
(lockstep or real time against the built-in SITL) and `offboard fly`.

Vehicles are duck-typed (this package never imports sitl/): a lockstep vehicle has
`receive(bytes)`, `advance(dt) -> bytes`, `t_s`, `truth` (pos_ned_m, q_wxyz, ...), `crashed`,
`pilot_set_mode(name)`; truth may also come from the autopilot's own estimate (fly).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

from offboard.config import Config
from offboard.errors import ConfigError
from offboard.link.base import VehicleLink
from offboard.link.faults import WireFaults
from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from offboard.runtime.loop import Driver, run_lockstep, run_realtime
from offboard.runtime.machine import Mission, MissionParams
from offboard.types import Observation, Quat, Vec3

SETTLE_TOL_M = 0.05

# fault kind -> the mission outcome that is its designed safe state
FAULT_OUTCOMES = {
    "target-loss": "hold:target-lost",
    "telemetry-loss": "hold:telemetry-stale",
    "nan-telemetry": "hold:telemetry-stale",
    "link-loss": "aborted:link-lost",
    "pilot-takeover": "aborted:pilot-takeover",
}
# which pilot mode a takeover switches to, per autopilot (vehicle-side names)
PILOT_MODE = {"px4": "POSCTL", "ardupilot": "ALT_HOLD"}


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """KIND@T[:DUR]: inject KIND at T s after servo engagement, for DUR s (None: until the end)."""

    kind: str
    at_s: float
    dur_s: float | None = None

    def active(self, rel_s: float) -> bool:
        return rel_s >= self.at_s and (self.dur_s is None or rel_s < self.at_s + self.dur_s)


def parse_fault(text: str) -> FaultSpec:
    """'target-loss@3', 'link-loss@2.5:4'. Raises ConfigError with the accepted forms."""
    kind, sep, rest = text.strip().partition("@")
    if kind not in FAULT_OUTCOMES or not sep:
        raise ConfigError(f"bad --fault {text!r}: expected KIND@T[:DUR], KIND one of {', '.join(FAULT_OUTCOMES)}")
    at, _, dur = rest.partition(":")
    try:
        at_s = float(at)
        dur_s = float(dur) if dur else None
    except ValueError:
        raise ConfigError(f"bad --fault {text!r}: T and DUR must be seconds") from None
    if not math.isfinite(at_s) or at_s < 0 or (dur_s is not None and (not math.isfinite(dur_s) or dur_s <= 0)):
        raise ConfigError(f"bad --fault {text!r}: T must be >= 0 and DUR > 0 s")
    return FaultSpec(kind, at_s, dur_s)


def tilt_deg(q: Quat) -> float:
    w, x, y, z = q
    c = 1.0 - 2.0 * (x * x + y * y)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


@dataclass
class Metrics:
    """Truth-based figures, counted from servo engagement. Error = pos - goal (NED, m)."""

    goal_ned_m: Vec3
    error_m: float = math.inf
    peak_tilt_deg: float = 0.0
    peak_tilt_servo_deg: float = 0.0        # only while our setpoints fly the vehicle
    min_altitude_m: float = math.inf
    last_violation_s: float | None = None   # last time (rel. engagement) error >= tol in servo
    below_since_s: float | None = None
    final_error_m: float | None = None
    servo_s: float = 0.0

    def update(self, rel_s: float, pos: Vec3, q: Quat, in_servo: bool) -> None:
        e = math.dist(pos, self.goal_ned_m)
        self.error_m = e
        self.peak_tilt_deg = max(self.peak_tilt_deg, tilt_deg(q))
        self.min_altitude_m = min(self.min_altitude_m, -pos[2])
        if in_servo:
            self.peak_tilt_servo_deg = max(self.peak_tilt_servo_deg, tilt_deg(q))
            self.servo_s = rel_s
            self.final_error_m = e
            if e >= SETTLE_TOL_M:
                self.last_violation_s = rel_s
                self.below_since_s = None
            elif self.below_since_s is None:
                self.below_since_s = rel_s

    @property
    def settle_time_s(self) -> float | None:
        if self.final_error_m is None or self.final_error_m >= SETTLE_TOL_M:
            return None
        return self.last_violation_s if self.last_violation_s is not None else 0.0


@dataclass
class FlightResult:
    outcome: str
    message: str
    summary: dict = field(default_factory=dict)
    safe: bool = False     # every injected fault ended in its designed safe state
    mission: Mission | None = None

    @property
    def exit_status(self) -> int:
        if self.summary.get("faults"):
            return 0 if self.safe else 1
        return 0 if self.outcome == "converged" else 1


def _summary(mission: Mission, metrics: Metrics, sim_time_s: float, wall_s: float, link: VehicleLink,
             outcome: str, extra: dict) -> dict:
    servo_s = metrics.servo_s
    fin = lambda x: None if x is None or not math.isfinite(x) else round(x, 4)  # noqa: E731
    engaged = mission.engaged_s is not None
    return {
        "outcome": outcome,
        "message": mission.message,
        "final_error_m": fin(metrics.final_error_m),
        "settle_time_s": fin(metrics.settle_time_s),
        "peak_tilt_deg": fin(metrics.peak_tilt_deg) if engaged else None,
        "min_altitude_m": fin(metrics.min_altitude_m) if engaged else None,
        "peak_tilt_servo_deg": fin(metrics.peak_tilt_servo_deg) if engaged else None,
        "setpoints_sent": mission.setpoints_sent,
        "setpoint_rate_hz": fin(mission.servo_setpoints / servo_s) if servo_s > 0 else None,
        "sim_time_s": round(sim_time_s, 3),
        "wall_time_s": round(wall_s, 3),
        "servo_time_s": round(servo_s, 3),
        "failsafes": [{"time_s": round(f.t_s, 3), "kind": f.kind, "action": f.action, "message": f.message}
                      for f in mission.failsafes],
        "transitions": [{"t_s": round(t.t_s, 3), "from": t.src, "to": t.dst, "reason": t.reason}
                        for t in mission.transitions],
        "hover_thrust_norm": mission.hover_norm,
        "hover_source": mission.hover_source,
        "samples": link.stats.samples,
        "samples_dropped": link.stats.samples_dropped,
        "rx_bad": link.stats.rx_bad,
        "setpoints_refused": link.stats.setpoints_refused,
        "envelope_clamps": mission.envelope_clamps,
        "params_restored": list(getattr(mission, "params_restored", [])),
        **extra,
    }


def _judge(outcome: str, faults: list[FaultSpec], fired: list[str], crashed: bool, airborne: bool,
           sent_after_stop: int) -> tuple[bool, str]:
    """Did the first fault that fired end in its designed safe state?"""
    if not faults:
        return outcome == "converged", ""
    if crashed:
        return False, "vehicle crashed"
    if not fired:
        return False, "no fault fired (servo ended before T?)"
    want = FAULT_OUTCOMES[fired[0]]
    if outcome != want:
        return False, f"{fired[0]}: outcome {outcome}, designed {want}"
    if fired[0] != "link-loss" and not airborne:
        return False, f"{fired[0]}: vehicle not airborne after hand-back"
    if fired[0] == "pilot-takeover" and sent_after_stop > 0:
        return False, f"pilot-takeover: {sent_after_stop} setpoints sent after the mode switch was seen"
    return True, f"{fired[0]}: {want}" + (" (autopilot failsafe in charge)" if fired[0] == "link-loss" else ", airborne")


class _Counter:
    """Counts SET_ATTITUDE_TARGET bytes after a moment (pilot-takeover: must be zero)."""

    def __init__(self):
        self.armed = False
        self.count = 0


def fly_lockstep(vehicle, cfg: Config, params: MissionParams, *, autopilot: str,
                 bearings: Callable[[object], "tuple[Vec3, ...] | None"],
                 faults: list[FaultSpec] = (), recorder=None, goal_ned_m: Vec3 | None = None,
                 confirm_s: float = 3.0, linger_s: float = 3.0, max_time_s: float = 200.0,
                 progress: Callable[[float, Mission, Metrics], None] | None = None) -> FlightResult:
    """Fly one mission against an in-process vehicle in lockstep.

    bearings(truth) -> bearings from the TRUE pose (the simulated camera). The servo is
    completed once the error stayed under 5 cm for confirm_s (faults pending: never early).
    After the mission ends the sim runs linger_s more (link loss: longer) to see the vehicle's
    own behaviour before judging the safe state."""
    faults = sorted(faults, key=lambda f: f.at_s)
    wire = WireFaults()
    counter = _Counter()

    def to_vehicle(b: bytes) -> None:
        b = wire.filter_out(b)
        if b:
            if counter.armed and b[0] == 0xFD and len(b) > 9 and int.from_bytes(b[7:10], "little") == 82:
                counter.count += 1
            vehicle.receive(b)

    transport = MemoryTransport(to_vehicle)
    link = PymavlinkLink(transport, vel_max_age_s=cfg.safety.telemetry_timeout_s,
                         on_rx=getattr(recorder, "mavlink_in", None) and (lambda t, b: recorder.mavlink_in(t, b)),
                         on_tx=getattr(recorder, "mavlink_out", None) and (lambda t, b: recorder.mavlink_out(t, b)))
    mission = Mission(cfg, link, params)
    goal = goal_ned_m if goal_ned_m is not None else tuple(cfg.desired.position_m)
    metrics = Metrics(goal)  # type: ignore[arg-type]
    camera_off = [False]

    def bearings_fn(obs: Observation):
        return None if camera_off[0] else bearings(vehicle.truth)

    driver = Driver(mission, link, bearings_fn, recorder)
    fired: list[str] = []
    state = {"done_at": None, "engaged_t": None, "takeover_t": None, "takeover_seen_t": None}
    wall0 = time.perf_counter()

    def after_tick(t: float) -> bool:
        tr = vehicle.truth
        if mission.engaged_s is not None and state["engaged_t"] is None:
            state["engaged_t"] = t
        eng = state["engaged_t"]
        rel = t - eng if eng is not None else 0.0
        if eng is not None:
            metrics.update(rel, tr.pos_ned_m, tr.q_wxyz, mission.state == "servo")
        if eng is not None:
            for f in faults:
                on = f.active(rel) and mission.engaged_s is not None
                if on and f.kind not in fired:
                    fired.append(f.kind)
                    if f.kind == "pilot-takeover":
                        vehicle.pilot_set_mode(PILOT_MODE.get(autopilot, "POSCTL"))
                        state["takeover_t"] = t
                if f.kind == "target-loss":
                    camera_off[0] = on
                elif f.kind == "telemetry-loss":
                    wire.drop_telemetry = on
                elif f.kind == "nan-telemetry":
                    wire.nan_attitude = on
                elif f.kind == "link-loss":
                    wire.drop_in = wire.drop_out = on
            pending = any(rel < f.at_s for f in faults)
            if mission.state == "servo" and not pending and metrics.below_since_s is not None \
                    and rel - metrics.below_since_s >= confirm_s and not faults:
                mission.complete()
        if not counter.armed and any(f.kind == "pilot-takeover" for f in mission.failsafes):
            counter.armed = True  # from the tick that saw the switch on: nothing may be sent
            state["takeover_seen_t"] = t
        if progress is not None:
            progress(t, mission, metrics)
        if getattr(vehicle, "crashed", False):
            return True
        if mission.finished:
            if state["done_at"] is None:
                state["done_at"] = t
            extra = 10.0 if fired and fired[0] == "link-loss" else 0.0
            return t - state["done_at"] >= linger_s + extra
        return False

    run_lockstep(vehicle, lambda b: transport.feed(wire.filter_in(b)), driver, cfg.control.rate_hz,
                 max_time_s, after_tick)
    wall = time.perf_counter() - wall0
    if not mission.finished:
        mission.stop("time-limit")
        outcome = "crashed" if getattr(vehicle, "crashed", False) else "aborted:time-limit"
    else:
        outcome = mission.outcome or "aborted:unknown"
    if getattr(vehicle, "crashed", False):
        outcome = "crashed"
    elif outcome == "done":
        outcome = "converged" if metrics.final_error_m is not None and metrics.final_error_m < SETTLE_TOL_M else "timeout"
    airborne = -vehicle.truth.pos_ned_m[2] > 0.3
    safe, why = _judge(outcome, faults, fired, getattr(vehicle, "crashed", False), airborne, counter.count)
    extra = {"autopilot": autopilot, "link": "inprocess", "faults": [f"{f.kind}@{f.at_s:g}" + (f":{f.dur_s:g}" if f.dur_s else "") for f in faults],
             "faults_fired": fired, "safe_state": safe if faults else None, "safe_state_message": why if faults else None,
             "vehicle_mode_at_end": getattr(vehicle, "mode_name", None), "airborne_at_end": airborne,
             "setpoints_after_takeover": counter.count,
             "takeover_detect_s": (round(state["takeover_seen_t"] - state["takeover_t"], 3)
                                   if state["takeover_seen_t"] is not None and state["takeover_t"] is not None else None)}
    summary = _summary(mission, metrics, vehicle.t_s, wall, link, outcome, extra)
    return FlightResult(outcome, mission.message, summary, safe, mission)


def fly_realtime(link: VehicleLink, cfg: Config, params: MissionParams, *, autopilot: str | None,
                 bearings: Callable[[Observation], "tuple[Vec3, ...] | None"],
                 truth: Callable[[], "tuple[Vec3, Quat] | None"], recorder=None, goal_ned_m: Vec3 | None = None,
                 confirm_s: float = 3.0, linger_s: float = 1.0, max_time_s: float = 120.0,
                 link_name: str = "udp", clock: Callable[[], float] = time.monotonic,
                 progress: Callable[[float, Mission, Metrics], None] | None = None,
                 faults: list[FaultSpec] = (), pilot_set_mode: Callable[[str], None] | None = None,
                 crashed: Callable[[], bool] = lambda: False) -> FlightResult:
    """Fly one mission in wall time. truth() -> (pos_ned_m, q_wxyz) of the vehicle (the sim's
    truth, or the autopilot's estimate for a real vehicle). Faults here: target-loss and
    pilot-takeover only (the wire-level ones need the lockstep transport)."""
    for f in faults:
        if f.kind not in ("target-loss", "pilot-takeover"):
            raise ConfigError(f"--fault {f.kind} needs --link inprocess (wire-level fault injection)")
    mission = Mission(cfg, link, params)
    goal = goal_ned_m if goal_ned_m is not None else tuple(cfg.desired.position_m)
    metrics = Metrics(goal)  # type: ignore[arg-type]
    camera_off = [False]

    def bearings_fn(obs: Observation):
        return None if camera_off[0] else bearings(obs)

    driver = Driver(mission, link, bearings_fn, recorder)
    state = {"engaged_t": None}
    fired: list[str] = []
    wall0 = clock()
    sent_at_takeover = [None]   # setpoints sent when the pilot switched
    seen_takeover = [None]      # (t, setpoints sent) on the tick that saw the switch
    takeover_t = [None]

    def after_tick(t: float) -> bool:
        if mission.engaged_s is not None and state["engaged_t"] is None:
            state["engaged_t"] = t
        eng = state["engaged_t"]
        rel = t - eng if eng is not None else 0.0
        tr = truth()
        if eng is not None and tr is not None:
            metrics.update(rel, tr[0], tr[1], mission.state == "servo")
        if eng is not None:
            for f in faults:
                on = f.active(rel)
                if on and f.kind not in fired:
                    fired.append(f.kind)
                    if f.kind == "pilot-takeover" and pilot_set_mode is not None:
                        pilot_set_mode(PILOT_MODE.get(autopilot or "px4", "POSCTL"))
                        sent_at_takeover[0] = link.stats.setpoints_sent
                        takeover_t[0] = t
                if f.kind == "target-loss":
                    camera_off[0] = on
            if mission.state == "servo" and not faults and metrics.below_since_s is not None \
                    and rel - metrics.below_since_s >= confirm_s:
                mission.complete()
        if seen_takeover[0] is None and any(f.kind == "pilot-takeover" for f in mission.failsafes):
            seen_takeover[0] = (t, link.stats.setpoints_sent)
        if progress is not None:
            progress(t, mission, metrics)
        return crashed()

    run_realtime(driver, cfg.control.rate_hz, max_time_s, clock=clock, after_tick=after_tick, linger_s=linger_s)
    wall = clock() - wall0
    outcome = mission.outcome or "aborted:time-limit"
    if not mission.finished:
        outcome = "aborted:time-limit"
    if crashed():
        outcome = "crashed"
    elif outcome == "done":
        outcome = "converged" if metrics.final_error_m is not None and metrics.final_error_m < SETTLE_TOL_M else "timeout"
    tr = truth()
    airborne = tr is not None and -tr[0][2] > 0.3
    # "stopped at once": nothing after the tick that saw the switch (as in lockstep); the
    # setpoints between the switch and its heartbeat are the detection latency, reported apart
    after = 0 if seen_takeover[0] is None else max(0, link.stats.setpoints_sent - seen_takeover[0][1])
    safe, why = _judge(outcome, list(faults), fired, crashed(), airborne, after)
    extra = {"autopilot": autopilot, "link": link_name, "faults": [f.kind for f in faults], "faults_fired": fired,
             "safe_state": safe if faults else None, "safe_state_message": why if faults else None,
             "airborne_at_end": airborne, "setpoints_after_takeover": after if fired else None,
             "takeover_detect_s": (round(seen_takeover[0][0] - takeover_t[0], 3)
                                   if seen_takeover[0] is not None and takeover_t[0] is not None else None)}
    summary = _summary(mission, metrics, wall, wall, link, outcome, extra)
    return FlightResult(outcome, mission.message, summary, safe, mission)
