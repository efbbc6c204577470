"""The mission state machine: one `step(now_s, obs)` per loop tick, no clock or I/O of its own.

    connect -> telemetry -> ready -> [takeoff] -> acquire -> prestream -> engage -> servo -> [land] -> handback -> done

It talks to the vehicle only through a VehicleLink's non-blocking calls, so the same machine is
driven by the lockstep SIM clock (tests, `offboard sim`) or by wall time (`offboard fly`): the
runner (runner.py) owns that clock and passes it as `now_s`.

Safety rules (each one has a test that injects its fault):
- target unseen > target_timeout_s, or telemetry stale > telemetry_timeout_s (including bad
  samples dropped): stream a level hover hold and switch to the autopilot's hold mode; stop
  streaming once the autopilot confirms it (outcome hold:<kind>).
- no MAVLink traffic > link_timeout_s: stop sending at once and report; the autopilot's own
  failsafe (offboard loss) takes over (aborted:link-lost).
- the vehicle leaves offboard while we servo (pilot switch): stop sending at once, reset the
  controller, report (aborted:pilot-takeover).
- every setpoint passes clamp_to_envelope (finite, rate, thrust, tilt) before the wire.
- stop(reason) (Ctrl-C, end of run) always goes through handback: never left in offboard
  without a stream.

Transitions and failsafes are handed to `on_event(kind, event)` as they happen ('tr' with a
Transition, 'fs' with a Failsafe), each stamped with both clocks (state.py), so the runner
writes them to the log at once.
"""

from __future__ import annotations

import math
from typing import Callable

from offboard.config import Config
from offboard.control.controller import Controller
from offboard.link.base import Pending, VehicleLink
from offboard.runtime.hold import HoldKeeper
from offboard.runtime.landing import LandingPhases, LandingRun
from offboard.runtime.leave import LeavePhases
from offboard.runtime.startup import StartPhases
from offboard.runtime.state import MissionParams
from offboard.runtime.state import REPEAT_MAX_S, STREAMING_STATES, Failsafe, Outcome, State, Tick, Transition
from offboard.runtime.target_servo import TargetServo
from offboard.safety.envelope import clamp_to_envelope, level_hold_command
from offboard.safety.watchdog import Watchdog
from offboard.types import Command, Observation

STATES = tuple(s.value for s in State)
EventSink = Callable[[str, object], None]


__all__ = ["Mission", "MissionParams", "Failsafe", "Transition", "Tick", "State", "Outcome", "STATES"]


class Mission(StartPhases, LandingPhases, LeavePhases, TargetServo):
    """Drive one flight. Read `state`, `outcome`, `failsafes`, `transitions` from outside.
    law: None = the backstepping Controller (rates, "offboard"); a BaselineController flies its
    targets in "guided" (target_servo.py), same phases and safety rules."""

    def __init__(self, cfg: Config, link: VehicleLink, params: MissionParams = MissionParams(),
                 on_event: EventSink | None = None, law=None):
        self.cfg = cfg
        self.link = link
        self.p = params
        self.law = law
        self.servo_mode = "offboard" if law is None else "guided"   # the generic mode the servo flies in
        self.on_event = on_event             # ('tr', Transition) / ('fs', Failsafe) as they happen
        self.on_wait: Callable[[str], None] | None = None  # 'waiting for ...' (ready phase)
        self.state: State = State.CONNECT
        self.outcome: Outcome | None = None  # str(): 'done' | 'hold:<kind>' | 'aborted:<reason>'
        self.message = ""
        self.failsafes: list[Failsafe] = []
        self.transitions: list[Transition] = []
        self.controller: Controller | None = None
        self.engaged_s: float | None = None  # when servo began (driving clock)
        self.engaged_t_vehicle_s: float | None = None
        self.hover_norm = cfg.vehicle.hover_thrust_norm
        self.hover_source = "config"
        link_timeout_s = params.link_timeout_s if params.link_timeout_s is not None else cfg.safety.link_timeout_s
        self.watchdog = Watchdog(cfg.safety.telemetry_timeout_s, cfg.safety.target_timeout_s, link_timeout_s)
        self.last_obs: Observation | None = None
        self.last_obs_s: float | None = None
        self.last_cmd: Command | None = None
        self.setpoints_sent = 0
        self.servo_setpoints = 0
        self.envelope_clamps = 0
        self.params_restored: list[str] = []
        self._entered_s = 0.0
        self._pending: Pending | None = None
        self._pending_s = -math.inf
        self._sub = ""
        self._seen = 0
        self._stop_reason: str | None = None
        self._handback_reason = ""
        self._handback_kind = ""
        self._telemetry_n = 0
        self._home_down_m: float | None = None
        self._complete = False
        self._started = False
        self.reacquires = 0                  # re-engagements after a target-lost hold
        self.first_engaged_s: float | None = None
        self.taught: list[Observation] = []  # teach_s: the observations recorded
        # after the hand-back: is it holding? (falls back through the dialect's holding modes)
        self.hold = HoldKeeper(params.handback_watch_s, params.hold_descent_limit_m, params.hold_move_limit_m)
        self.handback_why = ""               # why the hand-back chose its modes
        self.landing = LandingRun() if params.land else None   # landing.py: after the servo settles

    # ---------------------------------------------------------------- external requests
    def stop(self, reason: str = "interrupted") -> None:
        """Finish as soon as safely possible (Ctrl-C, end of run): always through handback."""
        if self._stop_reason is None:
            self._stop_reason = reason

    def complete(self) -> None:
        """The servo goal is reached (the caller judged it): hand back with outcome 'done'."""
        self._complete = True

    @property
    def finished(self) -> bool:
        return self.state == State.DONE

    @property
    def controller_name(self) -> str:
        """Which law flies: 'backstepping' | 'ibvs' | 'pbvs'."""
        return "backstepping" if self.law is None else str(self.law.kind)

    @property
    def streaming(self) -> bool:
        return self.state in STREAMING_STATES and self._streaming

    # ---------------------------------------------------------------- helpers
    def vehicle_time(self, now_s: float) -> float | None:
        """Vehicle time (s, autopilot boot clock) at host time now_s: the newest sample's t_s
        plus the host time since it arrived (equal to it while telemetry is fresh); None
        before any sample."""
        o, at = self.last_obs, self.last_obs_s
        if o is None or at is None:
            return None
        t = o.t_s + max(0.0, now_s - at)
        return t if math.isfinite(t) else None

    def _emit(self, kind: str, event) -> None:
        if self.on_event is not None:
            try:
                self.on_event(kind, event)
            except Exception:  # noqa: BLE001 - recording must never stop the mission
                pass

    def _go(self, now_s: float, dst: State, reason: str = "") -> None:
        tr = Transition(now_s, self.state, State(dst), reason, self.vehicle_time(now_s))
        self.transitions.append(tr)
        self._emit("tr", tr)
        self.state = State(dst)
        self._entered_s = now_s
        self._pending = None
        self._pending_s = -math.inf
        self._sub = ""

    def _finish(self, now_s: float, outcome: str, message: str) -> None:
        self.outcome = Outcome.parse(outcome)
        self.message = message
        self._streaming = False
        # the vehicle is the user's again: give back the parameters we changed to fly it
        try:
            self.params_restored = self.link.restore_params(now_s) or []
        except Exception:  # noqa: BLE001 - never raise on the way out
            self.params_restored = []
        self._go(now_s, State.DONE, outcome)

    def _failsafe(self, now_s: float, kind: str, action: str, message: str) -> None:
        t_servo = now_s - self.engaged_s if self.engaged_s is not None else None
        fs = Failsafe(t_servo, kind, action, message, now_s, self.vehicle_time(now_s))
        self.failsafes.append(fs)
        self._emit("fs", fs)

    def _request(self, now_s: float, make) -> Pending | None:
        """(Re)issue a request every retry_s until the caller sees its effect."""
        if self._pending is None or (self._pending.done and now_s - self._pending_s >= self.p.retry_s):
            self._pending = make()
            self._pending_s = now_s
        return self._pending

    def _send(self, now_s: float, cmd: Command, obs: Observation | None) -> Command | None:
        safe, changed = clamp_to_envelope(cmd, obs, self.cfg.limits, self.hover_norm)
        if changed:
            self.envelope_clamps += 1
        if self.link.send_setpoint(safe, now_s):
            self.setpoints_sent += 1
            if self.state == State.SERVO:
                self.servo_setpoints += 1
            self.last_cmd = safe
            return safe
        return None

    def _update_hover(self) -> None:
        h = self.link.hover_thrust_norm
        if h is not None and self.hover_source == "config":   # a measured hover stays
            self.hover_norm = h
            self.hover_source = "autopilot"

    def _altitude_m(self) -> float | None:
        if self.last_obs is None or self.last_obs.pos_ned_m is None:
            return None
        ref = self._home_down_m if self._home_down_m is not None else 0.0
        return ref - self.last_obs.pos_ned_m[2]

    # ---------------------------------------------------------------- the tick
    def step(self, now_s: float, obs: Observation | None) -> Tick:
        """One tick. obs: the newest valid observation since the last tick (with bearings, or
        bearings None when the target is not seen), or None. Never raises."""
        try:
            return self._step(now_s, obs)
        except Exception as exc:  # noqa: BLE001 - per-tick code must not raise
            # a bug here must not leave the vehicle in offboard without a stream
            if self.state not in (State.HANDBACK, State.DONE):
                self._failsafe(now_s, "internal-error", "handback", f"{type(exc).__name__}: {exc}")
                self._handback_reason, self._handback_kind = f"internal error: {exc}", "internal-error"
                self._go(now_s, State.HANDBACK, "internal error")
            return Tick()

    _streaming = False
    _hb_from_offboard = False

    def _step(self, now_s: float, obs: Observation | None) -> Tick:
        link = self.link
        if not self._started:  # the driving clock's origin is arbitrary (monotonic, sim time)
            self._started = True
            self._entered_s = now_s
            self.watchdog.arm(now_s)
        lrx = link.last_rx_s
        if lrx is not None:
            self.watchdog.note_rx(lrx)
        if obs is not None:
            self.last_obs, self.last_obs_s = obs, now_s
            self.watchdog.note_observation(now_s, obs.bearings_frd is not None)
            self._telemetry_n += 1
        if link.stats.samples_dropped > self.watchdog.dropped:
            self.watchdog.dropped = link.stats.samples_dropped
            self.watchdog.last_drop_reason = getattr(link, "last_drop_reason", "") or "bad sample"
        self._update_hover()
        st = self.state
        if st == State.DONE:
            if self.hold.watching:
                o = self.last_obs if self.last_obs_s == now_s else None
                self.hold.step(now_s, link, o.pos_ned_m if o is not None else None,
                               lambda nxt, msg: self._failsafe(now_s, "hold-failed", f"switch to {nxt}", msg))
            return Tick()
        if self._stop_reason is not None and st != State.HANDBACK:
            reason = self._stop_reason
            if st in STREAMING_STATES:
                self._failsafe(now_s, "stop", "handback", f"stop requested: {reason}")
                self._handback_reason, self._handback_kind = reason, "stopped"
                self._go(now_s, State.HANDBACK, reason)
                return self._handback(now_s)
            # nothing of ours is flying the vehicle: leave it in whatever mode it is in
            self._finish(now_s, f"aborted:{reason}", f"stopped before servo ({reason})")
            return Tick()
        return self._PHASES[st](self, now_s)

    def _stream_hold(self, now_s: float) -> Tick:
        if self.law is not None:
            return self._target_hold(now_s)
        return Tick(self._send(now_s, self._hold_cmd(now_s), self.last_obs))

    def _prestream(self, now_s: float) -> Tick:
        tick = self._stream_hold(now_s)
        pend = self._pending
        if pend is not None and pend.done and not pend.ok:
            self._streaming = False
            self._finish(now_s, "aborted:offboard-not-ready", pend.describe())
            return tick
        verdict = self.watchdog.check(now_s)
        if verdict.problem in ("link-lost", "telemetry-stale"):
            self._streaming = False
            self._failsafe(now_s, verdict.problem, "stop", verdict.message)
            self._finish(now_s, f"aborted:{verdict.problem}", verdict.message)
            return tick
        if (pend is None or pend.ok) and now_s - self._entered_s >= self.p.prestream_s:
            self._go(now_s, State.ENGAGE, f"streamed {self.p.prestream_s:g} s of {'hover' if self.law is None else 'hold'} setpoints")
        return tick

    def _engage(self, now_s: float) -> Tick:
        if self._reacquiring:
            return self._reacquire(now_s)
        tick = self._stream_hold(now_s)
        link = self.link
        if link.mode_is(self.servo_mode):
            self._engage_servo(now_s, f"vehicle in {link.mode_name}")
            return tick
        verdict = self.watchdog.check(now_s)
        if verdict.problem == "link-lost":
            self._streaming = False
            self._failsafe(now_s, verdict.problem, "stop", verdict.message)
            self._finish(now_s, "aborted:link-lost", verdict.message)
            return tick
        if now_s - self._entered_s > self.p.engage_timeout_s:
            msg = self._pending.describe() if self._pending is not None else "no answer"
            self._failsafe(now_s, "offboard-rejected", "handback", f"offboard mode refused: {msg}")
            self._handback_reason, self._handback_kind = f"offboard refused: {msg}", "offboard-rejected"
            self._go(now_s, State.HANDBACK, "offboard refused")
            return tick
        self._request(now_s, lambda: link.set_mode(self.servo_mode, now_s))
        return tick

    def _engage_servo(self, now_s: float, reason: str) -> None:
        """An engagement: the controller reset on the newest sample (thrust state at hover, u = m g;
        rate setpoint = measured), the watchdog armed. The first one builds the controller; a
        re-engagement after a target-lost hold resets the same one (its thrust estimate, learned
        while servoing, carries over; the runner logs the reset for replay)."""
        if self.law is not None:
            self._engage_law()
        else:
            if self.controller is None or self.first_engaged_s is None:
                self.controller = Controller(self.cfg, self.hover_norm)
            self.controller.reset(self.last_obs)
        self.engaged_s = now_s
        if self.first_engaged_s is None:
            self.first_engaged_s = now_s
        self.engaged_t_vehicle_s = self.last_obs.t_s if self.last_obs is not None else None
        self.watchdog.arm(now_s)
        self._ask_rc_params(now_s)   # the throttle channel's own parameters, now that it is known
        self._go(now_s, State.SERVO, reason)

    def _servo(self, now_s: float) -> Tick:
        verdict = self.watchdog.check(now_s)
        ended = self._lost_or_taken(now_s, verdict)
        if ended is not None:
            return ended
        if verdict.problem == "target-lost" and self.reacquires < getattr(self.p, "reacquire_max", 0):
            return self._lose_target(now_s, verdict.message)
        if verdict.problem is not None:
            self._failsafe(now_s, verdict.problem, f"level hold, then {self.p.handback}", verdict.message)
            self._handback_reason, self._handback_kind = verdict.message, verdict.problem
            self._go(now_s, State.HANDBACK, verdict.problem)
            return self._handback(now_s)
        if self.landing is not None and self.law is None and self._settled_for_landing(now_s):
            return self._begin_landing(now_s)
        # the servo time counts from the first engagement (a re-engagement does not extend it);
        # a landing ends by its own rule, not by the judge's
        if (self._complete and self.landing is None) or (self.p.servo_duration_s is not None and now_s - self.first_engaged_s >= self.p.servo_duration_s):
            self._handback_reason = "goal reached" if self._complete else "servo duration elapsed"
            self._handback_kind = "done"
            self._go(now_s, State.HANDBACK, self._handback_reason)
            return self._handback(now_s)
        if self.law is not None:
            return self._servo_target(now_s)
        o = self.last_obs
        fresh = o is not None and self.last_obs_s == now_s
        if fresh and o.bearings_frd is not None and self.controller is not None:
            cmd, status = self.controller.step(o)
            self._servo_cmd_s = now_s
            return Tick(self._send(now_s, cmd, o), status)
        if fresh and self.controller is not None:
            # a sample without the target: the law has nothing to act on, so level on the law's
            # hover estimate until the target is back or target_timeout_s trips. Repeating the
            # last body rates instead kept rolling at up to the rate limit (2 rad/s for 0.5 s is
            # 57 deg): the soft tilt limit only acts inside the law.
            hold = level_hold_command(o, self.controller.estimator.hover_norm, self.cfg.limits)
            self._servo_cmd_s = now_s   # a tick without a sample repeats this hold, not the hover stream
            return Tick(self._send(now_s, hold, o))
        # no new sample this tick: repeat the last setpoint so the stream stays continuous, for
        # a few control periods at most (telemetry slower than the loop); then level
        if self.last_cmd is not None and now_s - self._servo_cmd_s <= REPEAT_MAX_S:
            return Tick(self._send(now_s, self.last_cmd, o))
        return self._stream_hold(now_s)

    _servo_cmd_s = -math.inf


# state -> its phase (one method per state; DONE is handled in _step)
Mission._PHASES = {
    State.CONNECT: StartPhases._connect, State.TELEMETRY: StartPhases._telemetry, State.READY: StartPhases._ready,
    State.TAKEOFF: StartPhases._takeoff, State.ACQUIRE: StartPhases._acquire,
    State.PRESTREAM: Mission._prestream, State.ENGAGE: Mission._engage,
    State.SERVO: Mission._servo, State.LAND: LandingPhases._land, State.HANDBACK: LeavePhases._handback,
}
