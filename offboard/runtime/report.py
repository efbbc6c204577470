"""What a flight achieved: metrics counted from servo engagement, the verdict on injected
faults, and the JSON summary (the same keys for every link).

Errors are pos - goal in local NED (m). `Metrics` is fed one position source; the runner keeps
one on truth (when there is truth) and one on the autopilot's estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.runtime.faults import FaultInjector
from offboard.types import Quat, Vec3

SETTLE_TOL_M = 0.05


def tilt_deg(q: Quat) -> float:
    """Angle between body down and NED down (deg)."""
    w, x, y, z = q
    c = 1.0 - 2.0 * (x * x + y * y)
    # clamped for acos against rounding; a NaN attitude counts as level
    if not c < 1.0:
        c = 1.0
    elif not c > -1.0:
        c = -1.0
    return math.degrees(math.acos(c))


@dataclass
class Metrics:
    """Figures counted from servo engagement (rel_s: s since then). Error = |pos - goal| (m)."""

    goal_ned_m: Vec3
    error_m: float = math.inf
    peak_tilt_deg: float = 0.0
    peak_tilt_servo_deg: float = 0.0        # only while our setpoints fly the vehicle
    min_altitude_m: float = math.inf
    last_violation_s: float | None = None   # last time (rel. engagement) error >= tol in servo
    below_since_s: float | None = None
    final_error_m: float | None = None
    servo_s: float = 0.0

    def update(self, rel_s: float, pos: Vec3, q: Quat | None, in_servo: bool) -> None:
        # a NaN altitude never replaces the lowest (the comparison is false)
        e = math.dist(pos, self.goal_ned_m)
        self.error_m = e
        tilt = tilt_deg(q) if q is not None else None
        if tilt is not None and tilt > self.peak_tilt_deg:
            self.peak_tilt_deg = tilt
        h = -pos[2]
        if h < self.min_altitude_m:
            self.min_altitude_m = h
        if in_servo:
            if tilt is not None and tilt > self.peak_tilt_servo_deg:
                self.peak_tilt_servo_deg = tilt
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


class VelocityErrors:
    """|v_law - v_truth| (m/s, NED norm) on every servo tick: the velocity the law used (the
    velocity filter's when the controller reports one, else the autopilot's) against the
    truth source's. summary(): {"median", "p90"} (the sorted sample at floor(p n)), or None."""

    __slots__ = ("errors_m_s",)

    def __init__(self) -> None:
        self.errors_m_s: list[float] = []

    def update(self, law_vel_ned_m_s: Vec3, truth_vel_ned_m_s: Vec3) -> None:
        e = math.dist(law_vel_ned_m_s, truth_vel_ned_m_s)
        if math.isfinite(e):
            self.errors_m_s.append(e)

    def summary(self) -> dict | None:
        s = sorted(self.errors_m_s)
        if not s:
            return None
        q = lambda p: round(s[min(len(s) - 1, int(p * len(s)))], 4)  # noqa: E731
        return {"median": q(0.5), "p90": q(0.9)}


@dataclass
class FlightResult:
    """outcome: 'converged' | 'timeout' | 'crashed' | 'hold:<kind>' | 'aborted:<reason>'."""

    outcome: str
    message: str
    summary: dict = field(default_factory=dict)
    safe: bool = False     # every injected fault ended in its designed safe state
    mission: object = None

    @property
    def exit_status(self) -> int:
        if self.summary.get("faults"):
            return 0 if self.safe else 1
        return 0 if self.outcome in ("converged", "landed") else 1

    def to_json(self) -> dict:
        return self.summary


def fin(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else round(x, 4)


def outcome_text(summary: dict) -> str:
    """The outcome as a person should read it: 'converged' only when judged by truth, else
    'converged (by the estimate)' (the autopilot's own estimate, or the anchored camera
    position, can be off by metres while it reports centimetres)."""
    out = str(summary.get("outcome"))
    if out == "converged" and summary.get("position_source") not in (None, "sim-truth"):
        return "converged (by the estimate)"
    return out


def final_outcome(mission_outcome, finished: bool, crashed: bool, final_error_m: float | None) -> str:
    """The verdict string from the mission's outcome and the judged error."""
    if crashed:
        return "crashed"
    if not finished:
        return "aborted:time-limit"
    out = str(mission_outcome) if mission_outcome is not None else "aborted:unknown"
    if out == "done":
        return "converged" if final_error_m is not None and final_error_m < SETTLE_TOL_M else "timeout"
    return out


def judge(outcome: str, injector: FaultInjector, timeouts_s: dict[str, float], crashed: bool, airborne: bool,
          sent_after_stop: int) -> tuple[bool, str]:
    """Did the first fault that fired end in its designed state (which depends on how long
    it lasted: see FaultSpec.designed)?"""
    if not injector:
        return outcome == "converged", ""
    if crashed:
        return False, "vehicle crashed"
    first = injector.first()
    if first is None:
        return False, "no fault fired (servo ended before T?)"
    kind = first.kind
    want = first.designed(timeouts_s)
    if outcome not in want:
        return False, f"{kind}: outcome {outcome}, designed {' or '.join(sorted(want))}"
    if outcome == "converged":
        return True, f"{first}: shorter than its timeout, ridden through, converged"
    # a link loss may outlast the autopilot's own offboard-loss timeout: its failsafe (PX4
    # RTL, which lands) is then the designed end, airborne or not
    autopilot_in_charge = outcome == "aborted:link-lost" or (kind == "link-loss" and not airborne)
    if not autopilot_in_charge and not airborne:
        return False, f"{kind}: vehicle not airborne after hand-back"
    if kind == "pilot-takeover" and sent_after_stop > 0:
        return False, f"pilot-takeover: {sent_after_stop} setpoints sent after the mode switch was seen"
    return True, f"{kind}: {outcome}" + (" (autopilot failsafe in charge)" if autopilot_in_charge else ", airborne")


def event_lists(mission) -> dict:
    """failsafes and transitions for the JSON, in the order they happened. t_s: vehicle time
    (autopilot boot clock; None before the first sample), t_host_s: the runner's clock,
    t_servo_s: s since engagement (None before). A failsafe's 'time_s' is t_servo_s once
    engaged, else the host clock (one field on two clocks): read t_s / t_servo_s instead."""
    r3 = lambda x: None if x is None else round(x, 3)  # noqa: E731
    return {
        "failsafes": [{"time_s": round(f.time_s, 3), "kind": f.kind, "action": f.action, "message": f.message,
                       "t_s": r3(f.t_vehicle_s), "t_host_s": r3(f.t_host_s), "t_servo_s": r3(f.t_servo_s)}
                      for f in mission.failsafes],
        "transitions": [{"t_s": r3(t.t_vehicle_s), "t_host_s": r3(t.t_host_s), "from": t.src, "to": t.dst, "reason": t.reason}
                        for t in mission.transitions],
    }


def mission_summary(mission, metrics: Metrics, sim_time_s: float, wall_s: float, link, outcome: str) -> dict:
    """The keys every flight's JSON has, in one fixed order for every link."""
    servo_s = metrics.servo_s
    engaged = mission.engaged_s is not None
    ev = event_lists(mission)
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
        "failsafes": ev["failsafes"],
        "transitions": ev["transitions"],
        "hover_thrust_norm": mission.hover_norm,
        "hover_source": mission.hover_source,
        "samples": link.stats.samples,
        "samples_dropped": link.stats.samples_dropped,
        "rx_bad": link.stats.rx_bad,
        "position_messages": link.stats.position_messages,
        "setpoints_refused": link.stats.setpoints_refused,
        "envelope_clamps": mission.envelope_clamps,
        "params_restored": list(getattr(mission, "params_restored", [])),
    }


def landing_outcome(outcome: str, mission, watch) -> str:
    """'done:landed' becomes 'landed', or 'landed:off-pad' when the truth put the first contact
    farther than land.off_pad_limit_m from the pad centre; other outcomes stand."""
    if outcome != "done:landed":
        return outcome
    err = watch.error_m if watch is not None else None
    if err is not None and err > mission.cfg.land.off_pad_limit_m:
        return "landed:off-pad"
    return "landed"


def landing_fields(mission, watch, link) -> dict:
    """The landing's keys of the JSON summary (only a flight with --land has them):
    touchdown_error_m (horizontal, truth, from the pad centre), touchdown_speed_m_s (vertical,
    truth, just before contact), bounced (airborne again after the first contact), disarmed,
    touchdown_by, landing_phase (how far it got), blind_s (vehicle time the law first flew on
    the estimate); position_messages is the link's counter, in every summary."""
    run = mission.landing
    return {
        "touchdown_error_m": fin(watch.error_m) if watch is not None else None,
        "touchdown_speed_m_s": fin(watch.speed_m_s) if watch is not None else None,
        "bounced": watch.bounced if watch is not None and watch.contact_t_s is not None else None,
        "disarmed": bool(run.disarmed) or not bool(getattr(link, "armed", True)),
        "touchdown_by": run.touchdown_by or None,
        "landing_phase": run.sub,
        "landing_blind_t_s": fin(run.blind_s),
        "landing_climbs": run.climbs,
    }
