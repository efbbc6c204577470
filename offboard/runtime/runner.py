"""The one flight runner, for lockstep and real time.

    runner = FlightRunner(mission, link, clock, bearings=..., recorder=..., faults=..., truth=...)
    result = runner.run_lockstep(vehicle_step, rate_hz, max_time_s)     # SimClock
    result = runner.run_realtime(rate_hz, max_time_s)                   # MonotonicClock
    result.to_json()   # the same keys for every link

The runner owns the only clock: it reads it once per tick and hands `now_s` to the link (poll,
service, send) and the mission. Timeouts are on that host clock; log records carry vehicle time
(the samples' own t_s) with the host clock beside it. Transitions and failsafes go to the log as
they happen. After every tick the same code judges the flight (metrics on truth and on the
estimate, fault injection, the servo's completion, the pilot-takeover count), whichever loop runs.

Real time: SIGINT, SIGTERM and SIGHUP all ask the mission to stop (hand back to hold, restore
parameters); a second one does not cut the hand-back short (bounded by STOP_BOUND_S), a third
raises KeyboardInterrupt.
"""

from __future__ import annotations

import math
import signal
import time
from typing import Callable

from offboard.runtime import signals
from offboard.runtime.clock import Clock, SimClock, as_clock
from offboard.runtime.driver import BearingSource, Driver
from offboard.runtime.faults import FaultInjector
from offboard.runtime.hold import DriftWatch, hold_verdict
from offboard.runtime.machine import Mission
from offboard.runtime.report import (FlightResult, Metrics, final_outcome, fin, judge, landing_fields, landing_outcome,
                                     mission_summary)
from offboard.runtime.touchdown import TouchdownWatch
from offboard.types import Vec3

STOP_BOUND_S = 10.0          # longest hand-back after a stop request (s, host clock)
LINK_LOSS_LINGER_S = 10.0    # after link loss, watch the autopilot's own failsafe this much longer
HOLD_DRIFT_TOL_M = 0.3      # after the hand-back the height must stay this close (m)
HOLD_WATCH_BOUND = 4.0      # the hold watch, escalations included, lasts at most this many watches
STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")

TruthSource = Callable[[], object]   # -> TruthSample-like (pos_ned_m, q_wxyz) | (pos, q) | None


def _pos_q(tr) -> "tuple[Vec3, object] | None":
    if tr is None:
        return None
    if isinstance(tr, tuple):
        return tr[0], tr[1]
    return tr.pos_ned_m, getattr(tr, "q_wxyz", None)


class FlightRunner:
    """Fly `mission` over `link` on `clock`.

    bearings(obs): the camera (None: target not seen). truth(): the vehicle's true pose (sim
    truth, link.truth) or None; truth_label names it in the JSON ('sim-truth', 'anchored').
    faults: a FaultInjector (wire-level kinds need its `wire`), a list of FaultSpec, or None.
    goal_ned_m: where the servo should bring the vehicle (NED, m). confirm_s: the servo is
    complete after the error stayed under 5 cm this long, counted after the last fault ended. linger_s: keep servicing the link after the mission ended (see the
    autopilot's own behaviour). crashed(), vehicle_mode(), sim_time(): the simulator's, if any.
    progress(t_s, mission, metrics): called every tick (t_s since the start of the run).
    """

    def __init__(self, mission: Mission, link, clock: Clock | Callable[[], float], *,
                 bearings: BearingSource | None = None, recorder=None, faults: FaultInjector | None = None,
                 truth: TruthSource | None = None, truth_label: str = "sim-truth",
                 goal_ned_m: Vec3 | None = None, confirm_s: float = 3.0, linger_s: float = 1.0,
                 progress: Callable[[float, Mission, Metrics], None] | None = None,
                 crashed: Callable[[], bool] | None = None, vehicle_mode: Callable[[], str | None] | None = None,
                 sim_time: Callable[[], float] | None = None, link_name: str = "inprocess",
                 autopilot: str | None = None):
        self.mission = mission
        self.link = link
        self.clock = as_clock(clock)
        self.recorder = recorder
        if faults is None or isinstance(faults, (list, tuple)):
            faults = FaultInjector(faults or ())   # specs alone: real-time kinds only (no wire filter)
        self.faults = faults
        if truth is None and hasattr(link, "truth"):
            truth = lambda: link.truth  # noqa: E731 - the link's newest TruthSample
        self.truth = truth
        self.truth_label = truth_label
        goal = goal_ned_m if goal_ned_m is not None else tuple(mission.cfg.desired.position_m)
        self.truth_metrics = Metrics(goal)  # type: ignore[arg-type]
        self.estimate_metrics = Metrics(goal)  # type: ignore[arg-type]
        self._truth_seen = False
        self.confirm_s = confirm_s
        self.linger_s = linger_s
        self.progress = progress
        self.crashed = crashed or (lambda: False)
        self.vehicle_mode = vehicle_mode or (lambda: getattr(link, "mode_name", None))
        self.sim_time = sim_time
        self.link_name = link_name
        self.autopilot = autopilot
        self.signal_name: str | None = None
        self.warnings: list[str] = []
        self._signals = 0
        self._engaged_host: float | None = None
        self._takeover_seen: tuple[float, int] | None = None
        self._done_at: float | None = None
        self.handback_drift = DriftWatch()
        # a landing is judged by truth: first contact, where, how fast, and no bounce
        pad = tuple(g - d for g, d in zip(goal, mission.cfg.desired.position_m))   # the target centre
        self.touchdown = TouchdownWatch(mission.cfg.land.rest_height_m, pad) if getattr(mission, "landing", None) else None
        self._t0 = 0.0
        if mission.on_event is None:
            mission.on_event = self._on_event
        cam = bearings

        # a camera that says its frames' capture (Driver reads it beside the bearings): pass it
        # on; only such a camera may have the attribute (the Driver judges by its presence)
        has_capture = hasattr(cam, "capture")

        def bearings_fn(obs):
            if self.faults.camera_off:
                return None
            b = cam(obs)
            if has_capture:
                bearings_fn.capture = cam.capture
            return b

        if has_capture:
            bearings_fn.capture = None

        self.driver = Driver(mission, link, bearings_fn if cam is not None else None, recorder, truth=self.truth)

    @property
    def metrics(self) -> Metrics:
        """The metrics the flight is judged by: truth whenever truth came during the flight,
        else the autopilot's estimate."""
        return self.truth_metrics if self._truth_seen else self.estimate_metrics

    @property
    def position_source(self) -> str:
        """'sim-truth' (or the truth source's label, e.g. 'anchored') or 'estimate'."""
        if self.metrics is self.estimate_metrics:
            return "estimate"
        lab = self.truth_label
        return lab() if callable(lab) else lab

    # ------------------------------------------------------------------ shared per-tick logic
    def _on_event(self, kind: str, ev) -> None:
        rec = self.recorder
        if rec is None or not hasattr(rec, "event"):
            return
        if kind == "tr":
            rec.event("tr", ev.t_vehicle_s, ev.t_host_s, str(ev.src), str(ev.dst), ev.reason)
        elif kind == "fs":
            rec.event("fs", ev.t_vehicle_s, ev.t_host_s, ev.kind, ev.action, ev.message, t_servo_s=ev.t_servo_s)

    def _truth_pq(self):
        """(pos, q) of the truth source, or None (absent, or it failed: counted as absent)."""
        if self.truth is None:
            return None
        try:
            pq = _pos_q(self.truth())
        except Exception:  # noqa: BLE001 - a truth source's fault must not end a flight
            return None
        if pq is None or not all(map(math.isfinite, pq[0])):
            return None
        return pq

    def _after_tick(self, now_s: float) -> bool:
        """Judge, inject, complete; True ends the run (crash, or the linger after the end)."""
        m = self.mission
        if m.engaged_s is not None and self._engaged_host is None:
            self._engaged_host = now_s
        eng = self._engaged_host
        rel = now_s - eng if eng is not None else 0.0
        if eng is not None:
            in_servo = m.state == "servo"
            pq = self._truth_pq()
            if pq is not None:
                self._truth_seen = True
                self.truth_metrics.update(rel, pq[0], pq[1], in_servo)
                if self.touchdown is not None:
                    self.touchdown.update(now_s, pq[0], getattr(self.truth(), "vel_ned_m_s", None))
            o = m.last_obs
            if o is not None and o.pos_ned_m is not None and all(map(math.isfinite, o.pos_ned_m)) \
                    and not getattr(self.link, "no_position", False):   # a baro height is no position
                self.estimate_metrics.update(rel, o.pos_ned_m, o.q_wxyz, in_servo)
            if self.faults:
                self.faults.apply(rel, now_s)
                if self.faults.edges:
                    self._log_fault_edges(now_s, rel)
            met = self.metrics
            # complete once under 5 cm for confirm_s, counted from after the last fault ended
            # (a fault shorter than its timeout is ridden through: the servo must still converge)
            if m.state == "servo" and met.below_since_s is not None and not self.faults.pending(rel) \
                    and rel - max(met.below_since_s, self.faults.settled_since(rel)) >= self.confirm_s:
                m.complete()
        if getattr(m, "reacquires", 0) > self._reacquires_logged:
            # a re-engagement resets the same controller: the driver logs only new ones
            self._reacquires_logged = m.reacquires
            ctl = m.controller
            if self.recorder is not None and ctl is not None and hasattr(self.recorder, "controller_reset"):
                try:
                    self.recorder.controller_reset(ctl.state.t_s, ctl.estimator.seed_hover, None)
                except Exception:  # noqa: BLE001 - logging must never stop the loop
                    pass
        if self._takeover_seen is None and m.failsafes and any(f.kind == "pilot-takeover" for f in m.failsafes):
            # from the tick that saw the switch on, nothing may be sent
            self._takeover_seen = (now_s, self.link.stats.setpoints_sent)
        if self.progress is not None:
            try:
                self.progress(now_s - self._t0, m, self.metrics)
            except Exception as exc:  # noqa: BLE001 - a progress printer must not end a flight
                self.progress = None
                self.warnings.append(f"progress display stopped: {type(exc).__name__}: {exc}")
        if self.crashed():
            return True
        if m.finished:
            if self._done_at is None:
                self._done_at = now_s
            if self.mission.handed_back_mode is not None:
                self.handback_drift.update(self._position_m(), self.clock.now() - self._done_at)
            if self._stop_requested_at is not None:
                return True  # stopped by the user: no linger
            extra = LINK_LOSS_LINGER_S if self.faults.fired and self.faults.fired[0] == "link-loss" else 0.0
            watch = m.p.handback_watch_s if m.handed_back_mode is not None else 0.0
            if m.hold.watching and now_s - self._done_at < HOLD_WATCH_BOUND * watch + self.linger_s:
                return False   # a failed hold asked for the next mode: watch that one too
            return now_s - self._done_at >= max(self.linger_s, watch) + extra
        return False

    def _log_fault_edges(self, now_s: float, rel_s: float) -> None:
        """An injected fault starting or ending, written to the log as it happens ('fi')."""
        edges, self.faults.edges = self.faults.edges, []
        if self.recorder is None or not hasattr(self.recorder, "event"):
            return
        t_vehicle = self.mission.vehicle_time(now_s)
        for label, on in edges:
            try:
                self.recorder.event("fi", t_vehicle, now_s, label, "start" if on else "end", t_servo_s=rel_s)
            except Exception:  # noqa: BLE001 - logging must never stop the loop
                pass

    _stop_requested_at: float | None = None
    _reacquires_logged = 0
    def _position_m(self) -> Vec3 | None:
        """Position (NED, m) from truth if any, else the estimate."""
        pq = self._truth_pq()
        if pq is not None:
            return tuple(pq[0])
        o = self.mission.last_obs
        return tuple(o.pos_ned_m) if o is not None and o.pos_ned_m is not None else None

    def _request_stop(self, now_s: float, reason: str = "interrupted") -> None:
        self.mission.stop(reason)
        if self._stop_requested_at is None:
            self._stop_requested_at = now_s

    def _stop_bound_hit(self, now_s: float) -> bool:
        s = self._stop_requested_at
        return s is not None and (self.mission.finished or now_s - s > STOP_BOUND_S)

    # ------------------------------------------------------------------ lockstep
    def run_lockstep(self, vehicle_step: Callable[[float], float], rate_hz: float, max_time_s: float) -> FlightResult:
        """vehicle_step(dt_s) advances the simulated vehicle by dt_s, delivers its output to
        the link and returns its time (s): the SimClock follows it."""
        clock = self.clock
        dt = 1.0 / rate_hz
        self._t0 = clock.now()
        wall0 = time.perf_counter()
        # hot loop (every tick): the clock's kind and the driver looked up once
        sim = isinstance(clock, SimClock)
        tick = self.driver.tick
        while True:
            now = clock.now()
            if now - self._t0 >= max_time_s and self._stop_requested_at is None:
                if self.mission.finished:
                    break
                self._request_stop(now, "time-limit")  # hand back, never leave it in offboard
            try:
                t = vehicle_step(dt)
                if sim:
                    clock.set(t)
                now = clock.now()
                tick(now)
                if self._after_tick(now):
                    break
            except KeyboardInterrupt:
                self._request_stop(clock.now())
            # (no stop requested: never hit; a SimClock's reading has no side effect to keep)
            if (not sim or self._stop_requested_at is not None) and self._stop_bound_hit(clock.now()):
                break
        return self._result(time.perf_counter() - wall0)

    # ------------------------------------------------------------------ real time
    def run_realtime(self, rate_hz: float, max_time_s: float, trigger: str = "sample") -> FlightResult:
        """Wall-clock loop. trigger='sample': step as soon as an observation arrives (at most
        every 0.8 / rate_hz: the lowest telemetry-to-setpoint latency), else on the schedule
        so the stream stays continuous; trigger='timer': step exactly on the schedule."""
        clock, driver, link = self.clock, self.driver, self.link
        period = 1.0 / rate_hz
        self._t0 = t0 = clock.now()
        wall0 = time.perf_counter()
        next_t = t0
        last_step = -1e9
        wait = getattr(link, "wait_readable", None)
        old = signals.install(STOP_SIGNALS, self._on_signal)
        try:
            while True:
                try:
                    now = clock.now()
                    if self.signal_name is not None and self._stop_requested_at is None:
                        self._request_stop(now)
                    if now - t0 > max_time_s and self._stop_requested_at is None:
                        self._request_stop(now, "time-limit")
                    timeout = next_t - now
                    if timeout > 0:
                        if wait is not None:
                            wait(timeout)
                        else:
                            time.sleep(min(timeout, 0.001))
                    now = clock.now()
                    have = driver.poll(now)
                    due = now >= next_t
                    if (trigger == "sample" and have and now - last_step >= 0.8 * period) or due:
                        driver.step(now)
                        last_step = now
                        # schedule from the plan, not from now, so the timer stream does not
                        # drift; after a sample-triggered step the next deadline is one period on
                        next_t = next_t + period if due and trigger == "timer" else now + period
                        if next_t < now - period:  # fell behind (a stall): do not burst to catch up
                            next_t = now + period
                        if self._after_tick(now):
                            break
                except KeyboardInterrupt:   # SIGINT without our handler (not the main thread), or the third signal
                    if self._signals >= 3:
                        raise
                    self._request_stop(clock.now())
                if self._stop_bound_hit(clock.now()):
                    break
        finally:
            signals.restore(old)
        return self._result(time.perf_counter() - wall0)

    def _on_signal(self, signum, _frame) -> None:
        self._signals += 1
        if self.signal_name is None:
            self.signal_name = signal.Signals(signum).name
        if self._signals >= 3:
            raise KeyboardInterrupt  # the third: the user insists

    # ------------------------------------------------------------------ the verdict
    def _result(self, wall_s: float) -> FlightResult:
        m, met, link = self.mission, self.metrics, self.link
        crashed = bool(self.crashed())
        outcome = final_outcome(m.outcome, m.finished, crashed, met.final_error_m)
        pq = self._truth_pq()
        airborne = pq is not None and -pq[0][2] > 0.3
        seen = self._takeover_seen
        after = 0 if seen is None else max(0, link.stats.setpoints_sent - seen[1])
        w = m.watchdog
        timeouts = {"target": w.target_timeout_s, "telemetry": w.telemetry_timeout_s, "link": w.link_timeout_s}
        if getattr(m.p, "reacquire_max", 0) > 0:
            # re-acquire on: a target loss ends in the hold only once the window has passed too
            timeouts["target"] += m.p.reacquire_window_s
        hb = self.handback_drift
        watched = m.handed_back_mode is not None and hb.watched and not getattr(m, "handback_lands", False)
        hold_ok = (hb.height_drift_m <= HOLD_DRIFT_TOL_M and airborne) if watched else None
        outcome = hold_verdict(outcome, m.hold.failures, hold_ok, m.handed_back_mode)
        if self.touchdown is not None:
            outcome = landing_outcome(outcome, m, self.touchdown)
        safe, why = judge(outcome, self.faults, timeouts, crashed, airborne, after)
        faults = bool(self.faults)
        sim_s = self.sim_time() if self.sim_time is not None else wall_s
        s = mission_summary(m, met, sim_s, wall_s, link, outcome)
        tk = self.faults.takeover_host_s
        est = self.estimate_metrics
        s.update({
            "handback_mode": m.handed_back_mode, "handback_watch_s": round(hb.watched_s, 3) if watched else None,
            "handback_height_drift_m": fin(hb.height_drift_m) if watched else None,
            "handback_hold_ok": hold_ok,
            "handback_drift_m": fin(hb.drift_m) if watched else None,
            "handback_plan": m.handback_why or None, "hold_failed": list(m.hold.failures),
            "position_source": self.position_source, "estimate_error_m": fin(est.final_error_m),
            "velocity_estimate_error_m_s": self.driver.velocity_errors.summary() if self._truth_seen else None,
            "estimate_settle_time_s": fin(est.settle_time_s),
            "autopilot": self.autopilot, "link": self.link_name, "faults": self.faults.labels(),
            "faults_fired": list(self.faults.fired), "safe_state": safe if faults else None,
            "safe_state_message": why if faults else None, "vehicle_mode_at_end": self.vehicle_mode(),
            "airborne_at_end": airborne, "setpoints_after_takeover": after,
            "takeover_detect_s": round(seen[0] - tk, 3) if seen is not None and tk is not None else None,
        })
        path = getattr(self.recorder, "path", None)
        s["log_dir"] = str(path) if path is not None else None
        s["signal"] = self.signal_name
        s["reacquires"] = getattr(m, "reacquires", 0)   # re-engagements after a target-lost hold
        s["controller"] = getattr(m, "controller_name", "backstepping")   # which law flew
        if self.touchdown is not None:
            s.update(landing_fields(m, self.touchdown if self._truth_seen else None, link))
        s["warnings"] = list(self.warnings) + [str(w) for w in (getattr(link, "warnings", None) or [])]
        return FlightResult(outcome, m.message, s, safe, m)
