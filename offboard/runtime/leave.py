"""Leaving: the hover-hold stream and the hand-back (a mixin of `Mission`).

The hold stream (prestream, engage, a servo tick without a sample, the hand-back) is a level
attitude at the hover thrust, with a height hold: about the takeoff height (or where the stream
began) before the servo, about where the servo left it during the hand-back. The hand-back goes through the autopilot's dialect: `dialect.handback_modes(rc)`,
each mode requested once the one before is seen (or refused), LAND as the last resort after
handback_timeout_s.
"""

from __future__ import annotations

import dataclasses
import math

from offboard.runtime.hold import RcInput, handback_plan, rc_param_names
from offboard.runtime.state import State, Tick
from offboard.safety.envelope import level_hold_command
from offboard.types import Command, Observation

GRAVITY_M_S2 = 9.81
HOLD_KP_1_S2 = 4.0     # height hold of the hover stream: natural frequency 2 rad/s,
HOLD_KD_1_S = 4.0      # critically damped
HOLD_MAX_FRAC = 0.15
BRAKE_STOPPED_M_S = 0.3   # BRAKE has done its job below this speed: on to the position hold
BRAKE_MAX_S = 3.0


class LeavePhases:
    """_hold_cmd / _hold_height (the hover stream) and _handback."""

    def _hold_cmd(self, now_s: float, max_frac: float = HOLD_MAX_FRAC) -> Command:
        fresh = self.last_obs is not None and self.last_obs_s is not None and \
            now_s - self.last_obs_s <= self.cfg.safety.telemetry_timeout_s
        # stale attitude: zero rates (integrating a P law on an old attitude could tilt us away)
        cmd = level_hold_command(self.last_obs if fresh else None, self.hover_norm, self.cfg.limits)
        if fresh:
            cmd = self._hold_height(cmd, self.last_obs, max_frac)
        if not fresh:
            # stamp it on the vehicle clock (level_hold_command without an observation has no
            # time of its own: it said 0.0)
            t = self.vehicle_time(now_s)
            if t is not None:
                cmd = dataclasses.replace(cmd, t_s=t)
        return cmd

    def _hold_height(self, cmd: Command, o: Observation, max_frac: float = HOLD_MAX_FRAC) -> Command:
        """Hold the height the stream started at: the hover thrust corrected by a PD on the
        height error and the vertical speed (HOLD_KP_1_S2, HOLD_KD_1_S), at most
        +-max_frac of hover (HOLD_MAX_FRAC; more for the climb on thrust, startup.py). A hover parameter a few percent off (ArduPilot's thrust
        curve) otherwise climbs or sinks while the stream flies the vehicle before the servo
        (GUIDED flies attitude targets, the engage and hand-back seconds)."""
        vd = o.vel_ned_m_s[2]
        if not math.isfinite(vd):
            return cmd
        corr = HOLD_KD_1_S * vd
        ref, d = self._hold_ref_d, (o.pos_ned_m[2] if o.pos_ned_m is not None else None)
        if ref is not None and d is not None and math.isfinite(d):
            corr += HOLD_KP_1_S2 * (d - ref)
        frac = max(-max_frac, min(max_frac, corr / GRAVITY_M_S2))
        lim = self.cfg.limits
        th = min(max(cmd.thrust_norm * (1.0 + frac), lim.thrust_min_norm), lim.thrust_max_norm)
        if type(cmd) is Command:  # every hold tick: dataclasses.replace(cmd, thrust_norm=th), built directly
            return Command(cmd.t_s, cmd.rate_frd_rad_s, th)
        return dataclasses.replace(cmd, thrust_norm=th)

    _hold_ref_d: float | None = None

    def _ask_rc_params(self, now_s: float) -> None:
        """Ask for what the hand-back's pilot question needs (RCMAP_THROTTLE, THR_DZ, the
        throttle channel's RCn_*), where its hold modes read the throttle stick (ArduPilot)."""
        d, req = getattr(self.link, "dialect", None), getattr(self.link, "request_param", None)
        if d is None or req is None or not d.pilot_throttle or self.p.handback != "hold":
            return
        params = getattr(self.link, "params", None) or {}
        for name in rc_param_names(params):
            if name not in params:
                req(name, now_s)

    def handback_modes(self) -> tuple[str, ...]:
        """The generic modes to hand back to, in order (hold.handback_plan: ArduPilot BRAKE then
        LOITER only with a pilot on the sticks, else BRAKE then GUIDED; PX4 AUTO.LOITER; or
        MissionParams.handback alone); the reason goes to `handback_why`."""
        d = getattr(self.link, "dialect", None)
        if d is None:
            return (self.p.handback,)
        if getattr(self.link, "no_position", False) and self.p.handback == "hold":
            # every mode that holds without a pilot needs a position; LAND needs none
            self.handback_why = "no position estimate: the hold modes refuse, LAND"
            return ("land",)
        rc = getattr(self.link, "rc_input", None)
        modes, self.handback_why = handback_plan(d, self.p.handback, RcInput(*rc) if rc is not None else None,
                                                 getattr(self.link, "params", None) or {})
        return tuple(modes)

    @property
    def handback_lands(self) -> bool:
        """The hand-back's plan was LAND (not a hold that failed down to it): nothing to hold."""
        return self._hb_seq[-1:] == ("land",)

    def _handback(self, now_s: float) -> Tick:
        link = self.link
        if self._stop_reason is not None and self._handback_kind in ("", "stopped"):
            self._handback_kind = "stopped"
        if self.watchdog.check(now_s).problem == "link-lost":
            self._failsafe(now_s, "link-lost", "stop sending; autopilot failsafe", "link lost during hand-back")
            self._finish(now_s, "aborted:link-lost", "link lost during hand-back; the autopilot's own failsafe takes over")
            return Tick()
        if self._sub == "":
            self._hb_from_offboard = link.mode_is(self.servo_mode)
            self._hb_seq, self._hb_i = self.handback_modes(), 0
            self._hb_accepted = False
            self._hb_step_since = None
            # the hold stream holds the height the servo left it at, not the takeoff's
            o = self.last_obs
            d = o.pos_ned_m[2] if o is not None and o.pos_ned_m is not None else None
            self._hold_ref_d = d if d is not None and math.isfinite(d) else None
            if self.law is not None and self._hb_from_offboard:
                self._begin_handback_target(now_s)   # a law: hold position first (target_servo.py)
        seq = self._hb_seq
        late = now_s - self._entered_s > self.p.handback_timeout_s
        if self._holding_target(now_s) and not late:
            # the position-hold target first, while the vehicle flies our targets (ArduPilot:
            # GUIDED is also the last hand-back mode, so it holds this target from here on)
            self._sub = "sent"
            return self._stream_hold(now_s)
        if link.mode_is(seq[-1]) or (late and link.mode_is("land")):
            self.handed_back_mode = link.mode_name
            self.hold.begin(now_s, seq[-1] if link.mode_is(seq[-1]) else "land")
            self._finish(now_s, self._handback_outcome(), f"handed back in {link.mode_name}: {self._handback_reason}")
            return Tick()
        pend = self._pending
        if self._hb_i < len(seq) - 1:
            step = seq[self._hb_i]
            refused = pend is not None and pend.done and not pend.ok  # e.g. an autopilot without BRAKE
            if link.mode_is(step) and self._hb_step_since is None:
                self._hb_step_since = now_s
            if refused or (self._hb_step_since is not None and self._step_done(step, now_s - self._hb_step_since)):
                self._hb_i += 1
                self._hb_step_since = None
                self._pending, self._pending_s = None, -math.inf
        ours = (self.servo_mode, "land") + seq
        if self._sub != "" and self._hb_from_offboard and link.mode_name is not None \
                and not any(link.mode_is(m) for m in ours):
            # it left offboard for a mode we did not ask for (pilot, autopilot failsafe): it is
            # theirs now; streaming on or re-requesting hold would fight them
            self._finish(now_s, self._handback_outcome(), f"vehicle in {link.mode_name}: {self._handback_reason}")
            return Tick()
        if pend is not None and pend.ok:
            self._hb_accepted = True
        # keep the stream alive while the vehicle still flies it (offboard), and no longer: a
        # hold mode that takes attitude targets (ArduPilot GUIDED) would fly our last one
        # for GUID_TIMEOUT instead of holding position
        still_ours = link.mode_is(self.servo_mode) or link.mode_name is None
        tick = self._stream_hold(now_s) if still_ours and not self._hb_accepted else Tick()
        target = "land" if late and seq[-1] != "land" else seq[self._hb_i]  # hold refused: land is the last resort
        self._request(now_s, lambda: link.set_mode(target, now_s))
        self._sub = "sent"
        return tick

    # ------------------------------------------------------------- target lost: re-acquire
    _reacquiring = False

    def _lose_target(self, now_s: float, message: str) -> Tick:
        """Target lost with re-acquires left (MissionParams.reacquire_max): a level hover hold
        in offboard (the engage state, so the transitions show it) for reacquire_window_s."""
        w = self.p.reacquire_window_s
        self._failsafe(now_s, "target-lost", f"level hold, re-acquire within {w:g} s", message)
        o = self.last_obs  # hold the height the servo left it at
        d = o.pos_ned_m[2] if o is not None and o.pos_ned_m is not None else None
        self._hold_ref_d = d if d is not None and math.isfinite(d) else None
        self._reacquiring, self._seen = True, 0
        if self.controller is not None:
            self.controller.state.engaged = False
        self._go(now_s, State.ENGAGE, f"target lost: level hold, re-acquire within {w:g} s")
        return self._stream_hold(now_s)

    def _lost_or_taken(self, now_s: float, verdict, during: str = "") -> Tick | None:
        """The two rules that end a servo at once, in the servo and while re-acquiring: the link
        is lost (nothing we send arrives; the autopilot's offboard-loss failsafe takes over), or
        the vehicle left the servo mode (the pilot or the autopilot took it: never fight the
        mode). Both stop sending and finish; None when neither holds."""
        link = self.link
        if verdict.problem == "link-lost":
            self._failsafe(now_s, "link-lost", "stop sending; autopilot failsafe", verdict.message)
            self._finish(now_s, "aborted:link-lost", verdict.message + "; stopped sending, the autopilot's own failsafe takes over")
            return Tick()
        if not link.mode_is(self.servo_mode) and link.mode_name is not None:
            if self.controller is not None:
                self.controller.state.engaged = False
            msg = f"vehicle left {self.servo_mode} (now {link.mode_name}){during}; stopped sending"
            self._failsafe(now_s, "pilot-takeover", "stop sending", msg)
            self._finish(now_s, "aborted:pilot-takeover", msg)
            return Tick()
        return None

    def _reacquire(self, now_s: float) -> Tick:
        """Re-engage once the target is seen acquire_samples times in a row; hand back
        (hold:target-lost) when the window ends; the other safety rules as in the servo."""
        verdict = self.watchdog.check(now_s)
        ended = self._lost_or_taken(now_s, verdict, " while re-acquiring")
        if ended is not None:
            self._reacquiring = False
            return ended
        o = self.last_obs
        if o is not None and self.last_obs_s == now_s:
            self._seen = self._seen + 1 if o.bearings_frd is not None else 0
        stale = verdict.problem if verdict.problem not in (None, "target-lost") else None
        if stale is None and self._seen >= self.p.acquire_samples:
            self._reacquiring = False
            self.reacquires += 1
            self._engage_servo(now_s, f"target re-acquired ({self.reacquires} of {self.p.reacquire_max})")
            return self._stream_hold(now_s)
        if stale is not None or now_s - self._entered_s > self.p.reacquire_window_s:
            self._reacquiring = False
            msg = verdict.message if stale else f"target not re-acquired within {self.p.reacquire_window_s:g} s"
            kind = stale or "target-lost"
            self._failsafe(now_s, kind, f"level hold, then {self.p.handback}", msg)
            self._handback_reason, self._handback_kind = msg, kind
            self._go(now_s, State.HANDBACK, kind)
            return self._handback(now_s)
        return self._stream_hold(now_s)

    handed_back_mode: str | None = None   # the autopilot mode we handed back to (None: we did not)
    _hb_seq: tuple[str, ...] = ("hold",)
    _hb_accepted = False   # a hand-back mode was accepted: the stream is no longer needed
    _hb_step_since: float | None = None

    def _step_done(self, step: str, in_step_s: float) -> bool:
        """May the hand-back go on from `step`? BRAKE: once the vehicle has (nearly) stopped
        (BRAKE_STOPPED_M_S) or after BRAKE_MAX_S; any other step once it is seen."""
        if step != "brake":
            return True
        o = self.last_obs
        speed = math.sqrt(sum(c * c for c in o.vel_ned_m_s)) if o is not None else math.inf
        return (math.isfinite(speed) and speed < BRAKE_STOPPED_M_S) or in_step_s >= BRAKE_MAX_S
    _hb_i = 0

    def _handback_outcome(self) -> str:
        k = self._handback_kind
        if k == "done":
            return "done"
        if k == "stopped":
            return f"aborted:{self._stop_reason or 'interrupted'}"
        return f"hold:{k}"


