"""The imperative shell around Mission: poll the link, attach bearings, step, send, record.

Two drivers share `Driver.tick`:
- `run_lockstep(vehicle, ...)`: an in-process simulated vehicle with `receive(bytes)` /
  `advance(dt) -> bytes` and `t_s`; one control tick per `1 / rate_hz` of simulated time.
- `run_realtime(...)`: wall clock. Sample-triggered: a new observation is answered at once
  (lowest telemetry-to-setpoint latency), but never more often than ~rate_hz; when no sample
  comes the last setpoint is repeated on the rate_hz schedule so the stream stays continuous.
Ctrl-C asks the mission to stop: it keeps ticking until the autopilot holds (bounded time).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

from offboard.link.base import VehicleLink
from offboard.runtime.machine import Mission, Tick
from offboard.types import Observation, Vec3

BearingSource = Callable[[Observation], "tuple[Vec3, ...] | None"]


class Driver:
    """One tick: link.poll + service, newest observation (+ bearings), mission.step.

    bearings: returns the target's body-frame bearings for an observation (camera), None when
    not seen. recorder: optional FlightRecorder-like object (observation/status/command)."""

    def __init__(self, mission: Mission, link: VehicleLink, bearings: BearingSource | None,
                 recorder=None, on_tick: Callable[[float, Tick, Observation | None], None] | None = None):
        self.mission = mission
        self.link = link
        self.bearings = bearings
        self.recorder = recorder
        self.on_tick = on_tick
        self.pending_obs: Observation | None = None
        self.ticks = 0
        self.bearing_errors = 0
        self._recorded_controller = None

    def poll(self, now_s: float) -> bool:
        """Read input; True when a new observation is waiting for the next step."""
        obs = self.link.poll(now_s)
        if obs:
            o = obs[-1]  # the newest wins; older ones in the same read are superseded
            if self.bearings is not None:
                try:
                    b = self.bearings(o)
                except Exception:  # noqa: BLE001 - a camera fault is "target not seen"
                    b = None
                    self.bearing_errors += 1
                o = dataclasses.replace(o, bearings_frd=b)
            self.pending_obs = o
            if self.recorder is not None:
                _safe(self.recorder.observation, o)
        return self.pending_obs is not None

    def step(self, now_s: float) -> Tick:
        obs, self.pending_obs = self.pending_obs, None
        self.link.service(now_s)
        tick = self.mission.step(now_s, obs)
        self.ticks += 1
        if self.recorder is not None:
            ctl = getattr(self.mission, "controller", None)
            if ctl is not None and ctl is not self._recorded_controller:
                # a new engagement: replay must reset at the same observation, same seed
                self._recorded_controller = ctl
                _safe(self.recorder.controller_reset, ctl.state.t_s, ctl.estimator.seed_hover, None)
            if tick.status is not None:
                _safe(self.recorder.status, tick.status)
            if tick.command is not None:
                _safe(self.recorder.command, tick.command)
        if self.on_tick is not None:
            self.on_tick(now_s, tick, obs)
        return tick

    def tick(self, now_s: float) -> Tick:
        self.poll(now_s)
        return self.step(now_s)


def _safe(fn, *args) -> None:
    try:
        fn(*args)
    except Exception:  # noqa: BLE001 - logging must never stop the loop
        pass


def run_lockstep(vehicle, feed: Callable[[bytes], None], driver: Driver, rate_hz: float, max_time_s: float,
                 after_tick: Callable[[float], bool] | None = None) -> None:
    """Advance `vehicle` by 1/rate_hz per tick until the mission is done or max_time_s.

    feed: where the vehicle's output bytes go (the link's MemoryTransport.feed, possibly
    through a fault filter). after_tick(t) may return True to end the run early (it is also
    where the caller inspects truth, injects faults, draws progress)."""
    dt = 1.0 / rate_hz
    stopping_since: float | None = None
    while vehicle.t_s < max_time_s:
        try:
            feed(vehicle.advance(dt))
            driver.tick(vehicle.t_s)
            if after_tick is not None and after_tick(vehicle.t_s):
                break
        except KeyboardInterrupt:
            driver.mission.stop("interrupted")
            stopping_since = vehicle.t_s if stopping_since is None else stopping_since
        if driver.mission.finished and after_tick is None:
            break
        if stopping_since is not None and (driver.mission.finished or vehicle.t_s - stopping_since > 10.0):
            break


def run_realtime(driver: Driver, rate_hz: float, max_time_s: float,
                 clock: Callable[[], float] = time.monotonic,
                 after_tick: Callable[[float], bool] | None = None,
                 trigger: str = "sample", linger_s: float = 0.0) -> None:
    """Wall-clock loop. trigger='sample': step as soon as an observation arrives (at most
    every 0.8 / rate_hz), else on the schedule; trigger='timer': step exactly on the schedule.
    linger_s: keep servicing the link this long after the mission finished (observe the
    autopilot's own failsafe)."""
    period = 1.0 / rate_hz
    link = driver.link
    t0 = clock()
    next_t = t0
    last_step = -1e9
    done_at: float | None = None
    stop_at: float | None = None
    wait = getattr(link, "wait_readable", None)
    while True:
        try:
            now = clock()
            if now - t0 > max_time_s:
                break
            if done_at is None and driver.mission.finished:
                done_at = now
            if done_at is not None and now - done_at >= linger_s:
                break
            timeout = next_t - now
            if timeout > 0:
                if wait is not None:
                    wait(timeout)
                else:
                    time.sleep(min(timeout, 0.001))
            now = clock()
            have = driver.poll(now)
            due = now >= next_t
            if (trigger == "sample" and have and now - last_step >= 0.8 * period) or due:
                driver.step(now)
                last_step = now
                # schedule from the plan, not from now, so the timer stream does not drift;
                # after a sample-triggered step the next deadline is one period later
                next_t = next_t + period if due and trigger == "timer" else now + period
                if next_t < now - period:  # fell behind (a stall): do not burst to catch up
                    next_t = now + period
                if after_tick is not None and after_tick(now - t0):
                    break
        except KeyboardInterrupt:
            if stop_at is not None:
                raise  # second Ctrl-C: the user insists
            driver.mission.stop("interrupted")
            stop_at = clock()
        if stop_at is not None and (driver.mission.finished or clock() - stop_at > 10.0):
            break
