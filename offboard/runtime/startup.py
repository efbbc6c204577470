"""The mission's start phases: connect, telemetry, takeoff (a mixin of `Mission`).

Kept apart from the servo and hand-back phases (machine.py) so each file reads as one job;
they share Mission's helpers (_go, _finish, _request) and state. No clock, no I/O: `now_s` is
the runner's host clock.
"""

from __future__ import annotations

from offboard.runtime.state import State, Tick


class StartPhases:
    """connect -> telemetry -> [takeoff] -> acquire."""

    def _connect(self, now_s: float) -> Tick:
        if self.link.info is not None:
            self._go(now_s, State.TELEMETRY, f"{self.link.info.autopilot} system {self.link.info.system_id}")
            self._telemetry_n = 0
            self.link.request_telemetry(self.cfg.control.rate_hz, now_s)
            self._pending_s = now_s
        elif now_s - self._entered_s > self.p.connect_timeout_s:
            self._finish(now_s, "aborted:no-heartbeat", f"no autopilot heartbeat within {self.p.connect_timeout_s:g} s")
        return Tick()

    def _telemetry(self, now_s: float) -> Tick:
        el = now_s - self._entered_s
        if el >= 1.0 and self._telemetry_n >= self.p.min_telemetry_hz * 0.5 and self.last_obs is not None:
            if self.link.hover_thrust_norm is None and el < 3.0:
                if now_s - self._pending_s >= 1.0:
                    self._ask_hover(now_s)
                    self._pending_s = now_s
                return Tick()
            self.watchdog.arm(now_s)
            nxt = State.TAKEOFF if self.p.takeoff_alt_m is not None else State.ACQUIRE
            if nxt == State.ACQUIRE and not self.link.armed:
                self._finish(now_s, "aborted:not-armed", "vehicle is not armed and no takeoff was requested")
                return Tick()
            self._go(now_s, nxt, f"telemetry flowing, hover thrust {self.hover_norm:.3f} ({self.hover_source})")
            return Tick()
        if now_s - self._pending_s >= 1.0:  # ask again: a request may have been lost
            self.link.request_telemetry(self.cfg.control.rate_hz, now_s)
            self._ask_hover(now_s)
            self._pending_s = now_s
            self._telemetry_n = 0 if el < 1.0 else self._telemetry_n
        if el > self.p.telemetry_timeout_s:
            self._finish(now_s, "aborted:no-telemetry",
                         f"telemetry did not arrive within {self.p.telemetry_timeout_s:g} s "
                         f"({self._telemetry_n} usable samples; {self.link.stats.samples_dropped} dropped)")
        return Tick()

    def _ask_hover(self, now_s: float) -> None:
        req = getattr(self.link, "request_param", None)
        info = self.link.info
        if req is not None and info is not None:
            req("MPC_THR_HOVER" if info.autopilot == "px4" else "MOT_THST_HOVER", now_s)

    def _takeoff(self, now_s: float) -> Tick:
        link, p = self.link, self.p
        if now_s - self._entered_s > p.takeoff_timeout_s:
            self._finish(now_s, "aborted:takeoff-failed", f"takeoff not complete after {p.takeoff_timeout_s:g} s ({self._sub})")
            return Tick()
        if self._sub == "":
            self._sub = "mode"
        if self._sub == "mode":
            if link.mode_is("takeoff"):
                self._sub, self._pending = "arm", None
                if self.last_obs is not None and self.last_obs.pos_ned_m is not None:
                    self._home_down_m = self.last_obs.pos_ned_m[2]
            else:
                self._request(now_s, lambda: link.set_mode("takeoff", now_s))
        if self._sub == "arm":
            if link.armed:
                self._sub, self._pending = "command", None
            else:
                self._request(now_s, lambda: link.arm(True, now_s))
        if self._sub == "command":
            pend = self._request(now_s, lambda: link.takeoff(p.takeoff_alt_m, now_s))
            if pend is not None and pend.ok:
                self._sub, self._pending = "climb", None
            elif not link.armed and pend is not None and pend.done:
                self._sub, self._pending = "arm", None  # disarmed again (e.g. DISARM_DELAY)
        if self._sub == "climb":
            alt = self._altitude_m()
            o = self.last_obs
            if alt is not None and o is not None and alt >= 0.92 * p.takeoff_alt_m and abs(o.vel_ned_m_s[2]) < 0.3:
                self._go(now_s, State.ACQUIRE, f"took off to {alt:.2f} m")
        return Tick()
