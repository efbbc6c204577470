"""The mission's start phases: connect, telemetry, ready, takeoff, acquire (a mixin of `Mission`).

ready: before anything of ours flies the vehicle, wait (up to MissionParams.ready_timeout_s,
90 s by default: a real ArduPilot's EKF needs ~40 s after boot) for telemetry with a position
estimate in it, for a heading and position the autopilot's estimator trusts and healthy
sensors (estimator_ready.py: the link's `estimator` and `sensors`), and, before a takeoff, for
the autopilot's pre-arm checks (a recent 'PreArm:' / 'Preflight Fail' STATUSTEXT, or
`link.prearm_ok` False where the link has it, means not yet). A link without `estimator`
(MAVSDK), or an autopilot that sent no estimator status within STATUS_GRACE_S, is judged by
the position estimate and pre-arm alone, and the progress line says so. What it waits for goes
to `on_wait(text)` each time it changes (the CLI prints it); the transition out of `ready`
names what was waited for.

Without a GPS (the link's `no_position`: the autopilot said it has none and sends no position,
pymavlink_rx.py) the estimate is attitude and baro height: the ready phase asks the estimator
for those alone, and the takeoff cannot be the autopilot's (ArduPilot's GUIDED needs a
position): it arms in the rate mode (GUIDED_NOGPS) and climbs on thrust with the hover stream's
height hold about the baro height (leave.py), to the takeoff height and until the target is in
view; the servo then flies on the law's own velocity estimate.

Kept apart from the servo and hand-back phases (machine.py) so each file reads as one job;
they share Mission's helpers (_go, _finish, _request) and state. No clock, no I/O: `now_s` is
the runner's host clock.
"""

from __future__ import annotations

import math

from offboard.runtime.estimator_ready import STATUS_GRACE_S, estimator_waits
from offboard.runtime.state import State, Tick

TAKEOFF_SETTLED_M_S = 0.15   # the takeoff is over when the climb has (nearly) stopped
# the climb on thrust holds its height for seconds on a hover parameter that may be 20 % off
# the true hover (ArduPilot's MOT_THST_HOVER against its thrust curve, a payload): the hover
# stream's +-15 % could then not stop the climb
CLIMB_MAX_FRAC = 0.4
PREARM_PREFIXES = ("PreArm:", "Preflight Fail", "Arm: ")
PREARM_RECENT_S = 12.0   # ArduPilot repeats a failing PreArm text every ~30 s; PX4 on each try


def prearm_problem(link, now_s: float, since_s: float = -math.inf) -> str | None:
    """Why the autopilot will refuse to arm, as it told us, or None (ok, or it said nothing):
    link.prearm_ok (where the link decodes SYS_STATUS's pre-arm bit) wins; else a pre-arm
    STATUSTEXT newer than PREARM_RECENT_S and than since_s (host clock: when the position
    estimate began to flow; the usual boot complaint is its absence) in link.statustext."""
    ok = getattr(link, "prearm_ok", None)
    texts = getattr(link, "statustext", None) or ()
    recent = None
    for t, _sev, text in reversed(list(texts)):
        if now_s - t > PREARM_RECENT_S or t < since_s:
            break
        if text.startswith(PREARM_PREFIXES):
            recent = text
            break
    if ok is True:
        return None
    if ok is False:
        return recent or "the autopilot reports pre-arm checks failing"
    return recent


class StartPhases:
    """connect -> telemetry -> ready -> [takeoff] -> acquire (-> prestream, or teach)."""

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
            self._go(now_s, State.READY, f"telemetry flowing, hover thrust {self.hover_norm:.3f} ({self.hover_source})")
            return self._ready(now_s)
        if now_s - self._pending_s >= 1.0:  # ask again: a request may have been lost
            self.link.request_telemetry(self.cfg.control.rate_hz, now_s)
            self._ask_hover(now_s)
            self._pending_s = now_s
            self._telemetry_n = 0 if el < 1.0 else self._telemetry_n
        self._wait_for("telemetry" + (" (samples dropped as invalid)" if self.link.stats.samples_dropped else ""))
        limit = max(self.p.telemetry_timeout_s, self.p.ready_timeout_s)
        if el > limit:
            self._finish(now_s, "aborted:no-telemetry",
                         f"telemetry did not arrive within {limit:g} s "
                         f"({self._telemetry_n} usable samples; {self.link.stats.samples_dropped} dropped)")
        return Tick()

    def _ready(self, now_s: float) -> Tick:
        pairs = self._ready_waits(now_s)
        for key, _ in pairs:
            if key not in self.ready_waited_for:
                self.ready_waited_for += (key,)
        waits = [text for _, text in pairs]
        basis = self._ready_basis
        if not waits:
            self.watchdog.arm(now_s)
            nxt = State.TAKEOFF if self.p.takeoff_alt_m is not None else State.ACQUIRE
            if nxt == State.ACQUIRE and not self.link.armed:
                self._finish(now_s, "aborted:not-armed", "vehicle is not armed and no takeoff was requested")
                return Tick()
            waited = ", ".join(self.ready_waited_for) or "nothing"
            self._go(now_s, nxt, f"vehicle ready (waited for: {waited}; {basis or 'estimator status trusted'})")
            return Tick()
        self._wait_for(waits[0])
        if now_s - self._entered_s > self.p.ready_timeout_s:
            self._finish(now_s, "aborted:not-ready",
                         f"vehicle not ready within {self.p.ready_timeout_s:g} s: waiting for {'; '.join(waits)}")
        return Tick()

    def _ready_waits(self, now_s: float) -> list[tuple[str, str]]:
        """What the vehicle is not ready for yet, as (key, text) (empty: ready)."""
        waits = []
        o = self.last_obs
        if o is None or self.last_obs_s is None or now_s - self.last_obs_s > 1.0:
            waits.append(("telemetry", "telemetry"))
        elif o.pos_ned_m is None or not all(map(math.isfinite, o.pos_ned_m)):
            waits.append(("position estimate", "a position estimate (EKF origin / GPS)"))
            self._pos_since_s = None
        elif self._pos_since_s is None:
            self._pos_since_s = now_s
        waits += self._estimator_waits(now_s)
        if self.p.takeoff_alt_m is not None and not self.link.armed:
            since = self._pos_since_s if self._pos_since_s is not None else -math.inf
            why = prearm_problem(self.link, now_s, since)
            if why is not None:
                waits.append(("pre-arm checks", f"pre-arm checks ({why})"))
        return waits

    def _estimator_waits(self, now_s: float) -> list[tuple[str, str]]:
        """The estimator's and sensors' waits (estimator_ready); none, with _ready_basis saying
        why, when the link has no estimator report or the autopilot sent none in time."""
        link = self.link
        est = getattr(link, "estimator", None)
        if est is None and not self._ready_basis:
            if not hasattr(link, "estimator"):
                self._fall_back("this link reports no estimator status")
            elif now_s - self._entered_s < STATUS_GRACE_S:
                return [("estimator status", "the autopilot's estimator status (ESTIMATOR_STATUS / EKF_STATUS_REPORT)")]
            else:
                self._fall_back(f"no estimator status from the autopilot within {STATUS_GRACE_S:g} s (older firmware?)")
        return estimator_waits(est, getattr(link, "sensors", None), position=not self._no_position())

    def _no_position(self) -> bool:
        """The link says the autopilot has no GPS and no position estimate."""
        return bool(getattr(self.link, "no_position", False))

    def _fall_back(self, why: str) -> None:
        """Judge readiness without the estimator's status, and say so once on the progress line."""
        self._ready_basis = f"{why}: ready by the position estimate and pre-arm checks only"
        self._waiting_for = ""
        self._say(self._ready_basis)

    _ready_basis = ""   # how readiness is judged when not by the estimator's status
    def _wait_for(self, what: str) -> None:
        """Tell on_wait what the mission is waiting for, once per change."""
        if what != self._waiting_for:
            self._waiting_for = what
            self._say(f"waiting for {what}")

    def _say(self, text: str) -> None:
        cb = getattr(self, "on_wait", None)
        if cb is not None:
            try:
                cb(text)
            except Exception:  # noqa: BLE001 - a progress printer must not stop the mission
                pass

    _waiting_for = ""
    ready_waited_for: tuple[str, ...] = ()   # the kinds of wait the ready phase went through, in order
    _pos_since_s: float | None = None   # host time the position estimate began to flow

    def _ask_hover(self, now_s: float) -> None:
        req = getattr(self.link, "request_param", None)
        info = self.link.info
        if req is not None and info is not None:
            req("MPC_THR_HOVER" if info.autopilot == "px4" else "MOT_THST_HOVER", now_s)

    def _takeoff(self, now_s: float) -> Tick:
        link, p = self.link, self.p
        if self._no_position() or self._sub.startswith("thrust"):
            return self._takeoff_on_thrust(now_s)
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
            if alt is not None and o is not None and alt >= 0.92 * p.takeoff_alt_m \
                    and abs(o.vel_ned_m_s[2]) < TAKEOFF_SETTLED_M_S:
                self._go(now_s, State.ACQUIRE, f"took off to {alt:.2f} m")
        return Tick()

    def _takeoff_on_thrust(self, now_s: float) -> Tick:
        """The takeoff without a position: thrust made a throttle (prepare_offboard), the rate
        mode, arm, then the hover stream's height hold about home - takeoff_alt_m (baro) until
        the vehicle is there and the target has been seen acquire_samples times in a row; then
        on to acquire in the same tick, so the stream goes on into the prestream. The thrust
        that held it there is the hover thrust from then on."""
        link, p = self.link, self.p
        climbing = self._sub == "thrust-climb"
        if now_s - self._entered_s > p.takeoff_timeout_s and not climbing:
            self._finish(now_s, "aborted:takeoff-failed", f"takeoff on thrust not started after "
                         f"{p.takeoff_timeout_s:g} s ({self._sub})")
            return Tick()
        if self._sub in ("", "thrust"):
            self._sub, self._pending = "thrust-prepare", link.prepare_offboard(now_s)
        if self._sub == "thrust-prepare":
            pend = self._pending
            if pend is None or not pend.done:
                return Tick()
            if not pend.ok:
                self._finish(now_s, "aborted:offboard-not-ready", pend.describe())
                return Tick()
            self._sub, self._pending = "thrust-mode", None
        # the stream flows before arming too: PX4 arms in OFFBOARD only with a setpoint stream
        tick = Tick(self._send(now_s, self._hold_cmd(now_s, CLIMB_MAX_FRAC), self.last_obs))
        if self._sub == "thrust-mode":
            if not link.mode_is("offboard"):
                self._request(now_s, lambda: link.set_mode("offboard", now_s))
                return tick
            o = self.last_obs
            self._home_down_m = o.pos_ned_m[2] if o is not None and o.pos_ned_m is not None else 0.0
            self._hold_ref_d = self._home_down_m - p.takeoff_alt_m
            self._sub, self._pending = "thrust-arm", None
        if self._sub == "thrust-arm":
            if not link.armed:
                self._request(now_s, lambda: link.arm(True, now_s))
                return tick
            self._sub, self._pending, self._seen = "thrust-climb", None, 0
        o, alt = self.last_obs, self._altitude_m()
        if o is not None and self.last_obs_s == now_s:
            self._seen = self._seen + 1 if o.bearings_frd is not None else 0
        there = alt is not None and o is not None and alt >= 0.92 * p.takeoff_alt_m \
            and abs(o.vel_ned_m_s[2]) < TAKEOFF_SETTLED_M_S
        if there and (self._seen >= p.acquire_samples or now_s - self._entered_s > p.takeoff_timeout_s):
            if tick.command is not None:
                # settled: the thrust that holds it is the hover thrust, for the stream and the law
                self.hover_norm, self.hover_source = tick.command.thrust_norm, "measured in the climb on thrust"
            self._go(now_s, State.ACQUIRE, f"climbed on thrust to {alt:.2f} m (baro height; no position)")
            self._seen = p.acquire_samples if o.bearings_frd is not None else 0
            return self._acquire(now_s) if self._seen else tick
        return tick

    def _acquire(self, now_s: float) -> Tick:
        o = self.last_obs
        if o is not None and self.last_obs_s == now_s:
            self._seen = self._seen + 1 if o.bearings_frd is not None else 0
        if self._seen >= self.p.acquire_samples and getattr(self.p, "teach_s", None) is not None:
            return self._teach(now_s)
        if self._seen >= self.p.acquire_samples:
            self._go(now_s, State.PRESTREAM, "target in view")
            p = self.last_obs.pos_ned_m if self.last_obs is not None else None
            self._hold_ref_d = p[2] if p is not None and math.isfinite(p[2]) else None
            if self._hold_ref_d is not None and self._home_down_m is not None and self.p.takeoff_alt_m is not None:
                # after our takeoff: hold its height, never what its overshoot reached
                self._hold_ref_d = max(self._hold_ref_d, self._home_down_m - self.p.takeoff_alt_m)
            self._pending = self.link.prepare_offboard(now_s)
            self._streaming = True
            self._ask_rc_params(now_s)
            return self._prestream(now_s)
        if now_s - self._entered_s > self.p.acquire_timeout_s:
            self._finish(now_s, "aborted:target-not-found", f"target not in view within {self.p.acquire_timeout_s:g} s")
        return Tick()

    def _teach(self, now_s: float) -> Tick:
        """Teach by showing: record the observations with bearings (each with its attitude)
        for teach_s, then finish 'done:taught'; nothing is sent, the autopilot keeps flying (the
        acquire timeout still bounds it: the commands keep teach_s well below it)."""
        o = self.last_obs
        if o is not None and self.last_obs_s == now_s and o.bearings_frd is not None:
            self.taught.append(o)
        if self.taught and self.taught[-1].t_s - self.taught[0].t_s >= self.p.teach_s:
            self._finish(now_s, "done:taught", f"taught {len(self.taught)} samples over {self.p.teach_s:g} s; no servo")
        return Tick()
