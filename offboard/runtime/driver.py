"""One control tick: poll the link, attach bearings to the newest observation, step the
mission, record. The runner (runner.py) decides when a tick happens and on which clock.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

from offboard.link.base import VehicleLink
from offboard.runtime.machine import Mission
from offboard.runtime.report import VelocityErrors
from offboard.runtime.state import Tick
from offboard.types import Observation, Vec3

BearingSource = Callable[[Observation], "tuple[Vec3, ...] | None"]


class Driver:
    """poll(now_s) reads the link; step(now_s) steps the mission with the newest observation.

    bearings: the target's body-frame bearings for an observation (camera), None when not seen
    (an exception counts as not seen). recorder: optional FlightRecorder-like object
    (observation / status / command / controller_reset); its failures never stop the loop.
    truth: optional () -> TruthSample | None (the simulator's); with it, velocity_errors holds
    the error of the velocity the law used on every tick that stepped the controller."""

    def __init__(self, mission: Mission, link: VehicleLink, bearings: BearingSource | None,
                 recorder=None, on_tick: Callable[[float, Tick, Observation | None], None] | None = None,
                 truth: Callable[[], object] | None = None):
        self.mission = mission
        self.link = link
        self.bearings = bearings
        self.recorder = recorder
        self.on_tick = on_tick
        self.pending_obs: Observation | None = None
        self.ticks = 0
        self.bearing_errors = 0
        self._recorded_controller = None
        self.truth = truth
        self.velocity_errors = VelocityErrors()

    def poll(self, now_s: float) -> bool:
        """Read input; True when a new observation is waiting for the next step."""
        obs = self.link.poll(now_s)
        if obs:
            o = obs[-1]  # the newest wins; older ones in the same read are superseded
            changes: dict = {}
            if len(obs) > 1:
                acc = _mean_accel(obs)
                if acc is not None:   # a late read (a stall): the specific force over it, not its last sample
                    changes["accel_frd_m_s2"] = acc
            if self.bearings is not None:
                try:
                    changes["bearings_frd"] = b = self.bearings(self._camera_obs(o))
                    # a camera with a latency says which frame, of when: the velocity filter fuses it there
                    cap = getattr(self.bearings, "capture", None) if b is not None else None
                    if cap is not None:
                        changes["bearings_capture"] = cap
                except Exception:  # noqa: BLE001 - a camera fault is "target not seen"
                    changes["bearings_frd"] = None
                    self.bearing_errors += 1
            if o.t_host_s is None:  # every sample carries its arrival on the runner's clock
                changes["t_host_s"] = now_s
            if changes:
                o = dataclasses.replace(o, **changes)
            self.pending_obs = o
            if self.recorder is not None:
                _safe(self.recorder.observation, o)
        return self.pending_obs is not None

    def _camera_obs(self, o: Observation) -> Observation:
        """The observation the camera sees: with the law's own velocity estimate in place of
        the autopilot's where the law has one, so that the latency compensation moves the
        bearings by what the law believes (the autopilot's velocity errs; its error would
        become a pose error of the size latency x error)."""
        rel = getattr(getattr(self.mission, "controller", None), "relative", None)
        # only for a camera that says its frames' capture times: the filter then fuses each frame
        # at its own time; fused at now, a fix moved by the filter's own velocity would feed it back
        if rel is None or rel.x is None or not hasattr(self.bearings, "capture"):
            return o
        return dataclasses.replace(o, vel_ned_m_s=rel.velocity(o.vel_ned_m_s))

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
        if self.truth is not None and tick.status is not None and obs is not None:
            _safe(self._velocity_error, tick.status, obs)
        if self.on_tick is not None:
            self.on_tick(now_s, tick, obs)
        return tick

    def tick(self, now_s: float) -> Tick:
        self.poll(now_s)
        return self.step(now_s)


    def _velocity_error(self, status, obs: Observation) -> None:
        # a truth source may give only (pos, q) (the real-time runner's): the velocity is then
        # the link's own simulator truth, where it has one
        vel = getattr(self.truth(), "vel_ned_m_s", None)
        if vel is None:
            vel = getattr(getattr(self.link, "truth", None), "vel_ned_m_s", None)
        if vel is not None:
            extra = status.extra or {}
            self.velocity_errors.update(extra.get("velocity_estimate_ned_m_s", obs.vel_ned_m_s), vel)


def _mean_accel(obs: list[Observation]) -> Vec3 | None:
    """The mean of the read's finite specific-force samples (m/s^2, FRD), or None. After a
    stall the link delivers every sample since; the velocity filter integrates the newest
    one over the whole gap, and one noisy sample (PX4's accelerometer: ~1 m/s^2) held for a
    few tenths of a second is a velocity error of that size times the gap."""
    n = 0
    sx = sy = sz = 0.0
    for ob in obs:
        a = ob.accel_frd_m_s2
        if a is not None and a[0] == a[0] and a[1] == a[1] and a[2] == a[2] and abs(a[0]) + abs(a[1]) + abs(a[2]) < 1e6:
            sx, sy, sz, n = sx + a[0], sy + a[1], sz + a[2], n + 1
    return (sx / n, sy / n, sz / n) if n else None


def _safe(fn, *args) -> None:
    try:
        fn(*args)
    except Exception:  # noqa: BLE001 - logging must never stop the loop
        pass
