"""The baselines' streams (a mixin of `Mission`, used when it flies a law instead of the
backstepping Controller): position / velocity targets instead of body rates.

Everything else is the Mission's own: the phases, the watchdog and its rules (target lost ->
hold or re-acquire, telemetry stale -> hold, link lost -> stop sending, the vehicle left the
servo mode -> pilot-takeover, stop sending), the hand-back. What differs:
- the servo mode is the generic "guided" (PX4 OFFBOARD, ArduPilot GUIDED), where the autopilot
  flies SET_POSITION_TARGET_LOCAL_NED with its own position / velocity controllers;
- every hold stream (prestream, engage, a servo tick without a usable sample, re-acquire) is
  the law's hold(obs): IBVS zero velocity, PBVS the position where the hold began;
- every target passes clamp_velocity / clamp_position (the law's envelope, about the newest
  position estimate) before the wire; a non-finite one is never sent (the hold goes instead);
- the hand-back first streams a position target at the position where it began, while the
  vehicle still flies our targets (HANDBACK_TARGET_S), then the dialect's hand-back modes.

What the autopilot does when the targets stop (why the hand-back ends on a POSITION target):
real ArduCopter's ModeGuided (mode_guided.cpp) times a velocity / acceleration target out after
GUID_TIMEOUT (get_timeout_ms; prepare_offboard cuts it to 0.5 s): the velocity target is zeroed
and a yaw-rate command becomes a heading hold, so it decelerates to a stop; a POSITION target
never times out (pos_control_run only stops a commanded yaw rate): GUIDED holds it. Our SITL
does the same (sitl/ardupilot.py: "guided velocity timeout: stop", position targets held). GUIDED
is also ArduPilot's last hand-back mode (generic "hold"), so with no mode change at all the
vehicle would otherwise be left with our last velocity target for GUID_TIMEOUT. PX4 OFFBOARD
without a stream fails over after COM_OF_LOSS_T (RTL / the RC action): its hand-back mode
AUTO.LOITER is requested after the hold target, as for the backstepping law.
"""

from __future__ import annotations

import math

from offboard.baselines.setpoints import (Envelope, PositionSetpoint, VelocitySetpoint, clamp_position,
                                          clamp_velocity)
from offboard.runtime.state import REPEAT_MAX_S, State, Tick
from offboard.types import Observation

HANDBACK_TARGET_S = 0.3   # hand-back: the position-hold target streamed this long before the modes (s)
Target = VelocitySetpoint | PositionSetpoint


class TargetServo:
    """_target_hold / _servo_target / the hand-back's hold target, for Mission.law."""

    law = None                           # an offboard.baselines.adapter.BaselineController, or None
    last_target: Target | None = None    # the newest target sent (after the clamp)
    targets_refused = 0                  # targets not sent: not finite, or no estimate to clamp about
    _law_target: Target | None = None    # the newest target the law itself asked for (repeated)
    _law_target_s = -math.inf
    _hb_target: Target | None = None     # the hand-back's hold target
    _hb_target_since: float | None = None

    @property
    def envelope(self) -> Envelope:
        return getattr(self.law, "envelope", None) or Envelope()

    def _clamp_target(self, sp: object, obs: Observation | None) -> Target | None:
        """sp inside the law's envelope (a position about the newest estimate), or None."""
        if isinstance(sp, VelocitySetpoint):
            out = clamp_velocity(sp, self.envelope)
        elif isinstance(sp, PositionSetpoint):
            o = obs if obs is not None and obs.pos_ned_m is not None else self.last_obs
            out = clamp_position(sp, o.pos_ned_m, self.envelope) if o is not None and o.pos_ned_m is not None else None
        else:
            out = None
        if out is not None and _moved(out, sp):
            self.envelope_clamps += 1
        return out

    def _send_target(self, now_s: float, sp: object, obs: Observation | None) -> Target | None:
        """Clamp and send; the target sent, or None (nothing went out)."""
        try:
            safe = self._clamp_target(sp, obs)
        except Exception:  # noqa: BLE001 - a malformed target is refused, never raised
            safe = None
        if safe is None:
            self.targets_refused += 1
            return None
        if not self.link.send_position_target(safe, now_s):
            return None
        self.setpoints_sent += 1
        if self.state == State.SERVO:
            self.servo_setpoints += 1
        self.last_target = safe
        return safe

    def _target_hold(self, now_s: float) -> Tick:
        """The hold stream: the hand-back's position target in the hand-back, else the law's
        hold(obs); zero velocity when neither can be sent (the autopilot brakes and holds)."""
        o = self.last_obs
        sp = self._hb_target if self.state == State.HANDBACK else None
        if sp is None:
            try:
                sp = self.law.hold(o)
            except Exception:  # noqa: BLE001 - per-tick code must not raise
                sp = None
        if sp is None or self._send_target(now_s, sp, o) is None:
            self._send_target(now_s, VelocitySetpoint(o.t_s if o is not None else 0.0, (0.0, 0.0, 0.0), 0.0), o)
        return Tick()

    def _servo_target(self, now_s: float) -> Tick:
        """One servo tick of the law (the safety rules were checked by Mission._servo): a fresh
        sample with bearings -> law.step -> clamp -> send; None (nothing to follow) -> hold; no
        fresh sample -> the law's last target again for REPEAT_MAX_S at most, then hold."""
        o = self.last_obs
        fresh = o is not None and self.last_obs_s == now_s
        if fresh and o.bearings_frd is not None:
            try:
                sp = self.law.step(o)
            except Exception:  # noqa: BLE001 - the law's failure is "nothing to follow"
                sp = None
            if sp is not None and self._send_target(now_s, sp, o) is not None:
                self._law_target, self._law_target_s = sp, now_s
                return Tick()
            return self._target_hold(now_s)
        if not fresh and self._law_target is not None and now_s - self._law_target_s <= REPEAT_MAX_S:
            if self._send_target(now_s, self._law_target, o) is not None:
                return Tick()
        return self._target_hold(now_s)

    def _engage_law(self) -> None:
        """An engagement of the law (the first, or after a target-lost hold): reset on the newest sample."""
        self._law_target, self._law_target_s = None, -math.inf
        try:
            self.law.reset(self.last_obs)
        except Exception:  # noqa: BLE001
            pass

    def _begin_handback_target(self, now_s: float) -> None:
        """The hand-back's hold: a position target where the vehicle is now (its estimate), or
        zero velocity when there is none."""
        o = self.last_obs
        p = o.pos_ned_m if o is not None else None
        t = o.t_s if o is not None else 0.0
        if p is not None and all(map(math.isfinite, p)):
            self._hb_target = PositionSetpoint(t, tuple(p), None)
        else:
            self._hb_target = VelocitySetpoint(t, (0.0, 0.0, 0.0), 0.0)
        self._hb_target_since = now_s

    def _holding_target(self, now_s: float) -> bool:
        """Hand-back of a law: is the hold target still to be streamed before the modes? While
        the vehicle flies our targets, for HANDBACK_TARGET_S and until its HEARTBEAT was heard
        since the hold began (a silent link: the mode we see is stale, and ArduPilot's
        "already in GUIDED" would claim a hand-back nobody confirmed; the link timeout ends it)."""
        if self.law is None or self._hb_target_since is None:
            return False
        if not (self.link.mode_is(self.servo_mode) or self.link.mode_name is None):
            return False
        hb = getattr(self.link, "last_heartbeat_s", None)
        heard = hb is not None and hb >= self._hb_target_since
        return now_s - self._hb_target_since < HANDBACK_TARGET_S or not heard


def _moved(a: Target, b: Target) -> bool:
    """Did the clamp change the target (beyond rounding: a position is rebuilt about the estimate)?"""
    va = a.vel_ned_m_s + (a.yaw_rate_rad_s,) if isinstance(a, VelocitySetpoint) else a.pos_ned_m
    vb = b.vel_ned_m_s + (b.yaw_rate_rad_s,) if isinstance(b, VelocitySetpoint) else b.pos_ned_m
    return any(abs(x - y) > 1e-9 for x, y in zip(va, vb))
