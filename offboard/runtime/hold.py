"""Leaving the vehicle holding: which mode to hand back to, and whether that mode holds.

The decision (`handback_plan`) is pure. ArduCopter's pilot-stick holds (LOITER, POSHOLD,
ALT_HOLD) take their climb rate from the throttle stick (Copter::get_pilot_desired_climb_rate):
the throttle channel (RCMAP_THROTTLE) is a range channel whose PWM becomes a 0..1000 control
input (RC_Channel::pwm_to_range_dz with RCn_MIN, RCn_MAX and that channel's dead zone RCn_DZ),
and the vehicle holds its height only while that input is within THR_DZ of mid-stick (500).
The throttle's RCn_TRIM does not enter: a range channel has no centre. ArduCopter's SITL with
no transmitter reports RC_CHANNELS with eight channels, RSSI 255 (unknown) and the throttle at
1000 us: an RC link whose throttle is at the bottom, in which LOITER descends at PILOT_SPEED_DN
and lands. So a pilot has the sticks only when RC is reported and its throttle sits in that
band; otherwise the hand-back goes to modes that hold alone (BRAKE, then GUIDED).

`HoldKeeper` watches the hold after the hand-back on the autopilot's own estimate (what the
runtime has on a real vehicle): a descent beyond `MissionParams.hold_descent_limit_m` or a
horizontal move beyond `hold_move_limit_m` within `handback_watch_s` is a failed hold; it
switches to the dialect's next holding mode (Dialect.next_hold) and watches that one too.
Times are the runner's host clock (s); positions local NED (m).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Callable

THROTTLE_RANGE = 1000.0    # RC_Channel high_in of the throttle (set_range(1000))
THROTTLE_MID = 500.0       # Copter::get_throttle_mid() (toy mode aside)
THR_DZ_MAX = 400.0         # get_pilot_desired_climb_rate constrains THR_DZ to 0..400
RC_UNUSED = (0, 65535)     # RC_CHANNELS chanN_raw of a channel that is not there


@dataclass(frozen=True)
class RcInput:
    """One RC_CHANNELS: chancount, rssi (0 no signal, 255 unknown), chan1..18_raw (us)."""

    chancount: int
    rssi: int
    raw_us: tuple[int, ...]


def throttle_channel(params: Mapping[str, float]) -> int | None:
    """RCMAP_THROTTLE (1-based channel number), None until it was read."""
    v = params.get("RCMAP_THROTTLE")
    if v is None or not math.isfinite(v) or not 1 <= int(v) <= 16:
        return None
    return int(v)


def rc_param_names(params: Mapping[str, float]) -> tuple[str, ...]:
    """The parameters the decision needs: RCMAP_THROTTLE and THR_DZ, then (once the channel
    is known) that channel's RCn_MIN, RCn_MAX, RCn_TRIM and RCn_DZ."""
    ch = throttle_channel(params)
    names = ("RCMAP_THROTTLE", "THR_DZ")
    if ch is None:
        return names
    return names + tuple(f"RC{ch}_{k}" for k in ("MIN", "MAX", "TRIM", "DZ"))


def throttle_control_in(pwm_us: float, min_us: float, max_us: float, dead_zone_us: float) -> float:
    """RC_Channel::pwm_to_range_dz: the throttle PWM (us) as ArduPilot's 0..1000 control input."""
    r = min(max(pwm_us, min_us), max_us)
    low = min_us + dead_zone_us
    if r > low and max_us > low:
        return THROTTLE_RANGE * (r - low) / (max_us - low)
    return 0.0


def pilot_on_sticks(rc: RcInput | None, params: Mapping[str, float]) -> tuple[bool, str]:
    """Does a pilot hold the sticks so that a pilot-stick hold (ArduPilot LOITER) holds its
    height? (answer, why). Anything unknown (no RC_CHANNELS, a parameter not read) is no."""
    if rc is None or rc.chancount <= 0:
        return False, "no RC input reported"
    if rc.rssi == 0:
        return False, "RC reports no signal (RSSI 0)"
    ch = throttle_channel(params)
    if ch is None:
        return False, "RCMAP_THROTTLE not read"
    need = (f"RC{ch}_MIN", f"RC{ch}_MAX", f"RC{ch}_DZ", "THR_DZ")
    vals = [params.get(n) for n in need]
    if any(v is None or not math.isfinite(v) for v in vals):
        missing = [n for n, v in zip(need, vals) if v is None or not math.isfinite(v)]
        return False, f"{', '.join(missing)} not read"
    lo, hi, dz, thr_dz = vals
    if ch > rc.chancount or ch > len(rc.raw_us) or rc.raw_us[ch - 1] in RC_UNUSED or hi <= lo:
        return False, f"throttle channel {ch} not among the {rc.chancount} RC channels"
    pwm = rc.raw_us[ch - 1]
    c = throttle_control_in(pwm, lo, hi, dz)
    band = min(max(thr_dz, 0.0), THR_DZ_MAX)
    where = f"throttle (RC{ch}) {pwm} us = {c:.0f}/1000"
    if abs(c - THROTTLE_MID) <= band:
        return True, f"{where}, inside THR_DZ {band:g} of mid-stick"
    return False, f"{where}, outside THR_DZ {band:g} of mid-stick (a stick hold would {'climb' if c > THROTTLE_MID else 'descend'})"


def handback_plan(dialect, requested: str, rc: RcInput | None, params: Mapping[str, float]) -> tuple[tuple[str, ...], str]:
    """The generic modes to hand back to, in order, and why. requested 'hold': the dialect's
    list (ArduPilot BRAKE then LOITER only with a pilot on the sticks, else BRAKE then GUIDED;
    PX4 AUTO.LOITER); any other: that mode alone."""
    if requested != "hold":
        return (requested,), f"{requested} as asked"
    if not dialect.pilot_throttle:
        return dialect.handback_modes(False), f"{dialect.label} holds without sticks"
    ok, why = pilot_on_sticks(rc, params)
    return dialect.handback_modes(ok), why


def handback_refusal(mode: str, dialects: Iterable) -> str | None:
    """Why `--handback mode` cannot be flown with these dialects (None: it can): the mode
    must hold position with no pilot on the sticks on every one of them."""
    for d in dialects:
        if mode != "hold" and mode not in d.holds_alone:
            ok = ", ".join(sorted({"hold"} | set(d.holds_alone)))
            what = "is not a mode" if mode not in d.modes else "does not hold without a pilot on the sticks"
            return f"--handback {mode}: on {d.label} it {what}; choose one of {ok}"
    return None


class HoldKeeper:
    """Watches the hold after the hand-back and falls back through the dialect's holding modes
    when it fails. failures: one message per failed hold, in order."""

    def __init__(self, watch_s: float, descent_limit_m: float, move_limit_m: float):
        self.watch_s = watch_s
        self.descent_limit_m = descent_limit_m
        self.move_limit_m = move_limit_m
        self.failures: list[str] = []
        self.generic: str | None = None   # the mode being watched (or asked for)
        self._since_s: float | None = None
        self._ref: tuple[float, float, float] | None = None
        self._asked_s = -math.inf

    @property
    def watching(self) -> bool:
        return self.generic is not None

    def begin(self, now_s: float, generic: str) -> None:
        """Watch `generic` (the mode handed back to) from now; LAND is not a hold."""
        if self.watch_s <= 0.0 or generic == "land":
            self.generic = None
            return
        self.generic, self._since_s, self._ref = generic, now_s, None

    def step(self, now_s: float, link, pos_ned_m, fail: Callable[[str, str], None]) -> None:
        """One tick. pos_ned_m: the newest estimate (None/non-finite: nothing to judge).
        fail(next_mode, message) is called once per failed hold."""
        g = self.generic
        if g is None:
            return
        if not link.mode_is(g):
            if link.mode_name is not None and self._since_s is not None and self._ref is not None:
                self.generic = None   # someone else chose a mode: theirs now
                return
            if now_s - self._asked_s >= 0.5:
                self._asked_s = now_s
                link.set_mode(g, now_s)
            return
        if self._since_s is None:
            self._since_s = now_s
        if now_s - self._since_s >= self.watch_s:
            self.generic = None   # held for the whole watch (or nothing came to judge it by)
            return
        if pos_ned_m is None or not all(map(math.isfinite, pos_ned_m)):
            return
        if self._ref is None:
            self._ref = tuple(pos_ned_m)
            return
        down = pos_ned_m[2] - self._ref[2]
        moved = math.hypot(pos_ned_m[0] - self._ref[0], pos_ned_m[1] - self._ref[1])
        el = now_s - self._since_s
        why = None
        if down > self.descent_limit_m:
            why = f"descended {down:.2f} m in {el:.1f} s (limit {self.descent_limit_m:g} m)"
        elif moved > self.move_limit_m:
            why = f"moved {moved:.2f} m in {el:.1f} s (limit {self.move_limit_m:g} m)"
        if why is not None:
            nxt = link.dialect.next_hold(g) if getattr(link, "dialect", None) is not None else "land"
            msg = f"hold failed in {link.mode_name}: {why}; switching to {nxt}"
            self.failures.append(msg)
            fail(nxt, msg)
            self.generic, self._since_s, self._ref, self._asked_s = nxt, None, None, -math.inf
            if nxt == "land":
                link.set_mode(nxt, now_s)
                self.generic = None
            return


def hold_verdict(outcome: str, failures: list[str], hold_ok_by_truth: bool | None, mode: str | None) -> str:
    """A mission that did not end holding has not converged (nor merely timed out): a failed
    hold seen by the runtime, or by the judge's truth (hold_ok_by_truth False), makes the
    outcome 'hold-failed:<mode handed back to>'. Every other outcome stands."""
    if outcome not in ("converged", "timeout"):
        return outcome
    if failures or hold_ok_by_truth is False:
        return f"hold-failed:{mode or 'unknown'}"
    return outcome


@dataclass
class DriftWatch:
    """After the hand-back, how far the vehicle wanders from where it was handed back: the
    height (m) and the 3-D distance (m), the largest seen so far, judged on whatever position
    the runner has (sim truth when there is one, else the autopilot's estimate; local NED)."""
    h0_m: float | None = None
    p0_ned_m: "tuple[float, float, float] | None" = None
    height_drift_m: float = 0.0
    drift_m: float = 0.0
    watched_s: float = 0.0

    def update(self, pos_ned_m, watched_s: float) -> None:
        """pos_ned_m: the vehicle's position now (or None: nothing to judge this tick)."""
        if pos_ned_m is None:
            return
        h = -pos_ned_m[2]
        if self.h0_m is None:
            self.h0_m, self.p0_ned_m = h, tuple(pos_ned_m)
        self.height_drift_m = max(self.height_drift_m, abs(h - self.h0_m))
        self.drift_m = max(self.drift_m, math.dist(pos_ned_m, self.p0_ned_m))
        self.watched_s = watched_s

    @property
    def watched(self) -> bool:
        return self.h0_m is not None
