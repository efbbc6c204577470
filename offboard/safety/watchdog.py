"""Pure safety checks: input sanity and freshness watchdogs. No clock, no I/O, never raise.

The runtime passes `now_s` (the same clock it drives the loop with) and the time stamps of the
last good inputs; the verdicts here decide hold / hand-back, the state machine acts on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.types import Observation

# Physical plausibility bounds for telemetry. Anything outside is a decoding or estimator
# fault, never a real multirotor state: drop the sample rather than servo on it.
MAX_RATE_RAD_S = 35.0          # ~2000 deg/s, the usual gyro full scale
MAX_SPEED_M_S = 100.0
MAX_POS_M = 1.0e5
QUAT_NORM_TOL = 0.05           # |q| must be 1 within this
MAX_BEARING_NORM_ERR = 0.05


_isfinite = math.isfinite


def _all_finite(xs) -> bool:
    """Every element a real number (int or float, not bool) that is neither NaN nor infinite.
    The float test comes first: telemetry is plain floats, and this runs on every sample."""
    for x in xs:
        if not ((type(x) is float or (isinstance(x, (int, float)) and type(x) is not bool)) and _isfinite(x)):
            return False
    return True


def _vector_problem(v, n: int, max_abs: float, not_finite: str, too_large: str) -> str | None:
    """not_finite unless v holds n finite reals; too_large when a component exceeds max_abs."""
    if len(v) != n or not _all_finite(v):
        return not_finite
    for c in v:
        if abs(c) > max_abs:
            return too_large
    return None


def _norm_off(x: float, y: float, z: float, w: float = 0.0) -> float:
    return abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0)


def observation_problem(obs: Observation) -> str | None:
    """None when the sample is usable, else a short reason ('non-finite velocity', ...).

    Any object is judged: vectors may be tuples, lists or arrays; a field that is missing or
    cannot be read is 'malformed sample (<exception>)'."""
    try:
        t = obs.t_s
        if not _all_finite((t,)) or t < 0.0:
            return "non-finite or negative time stamp"
        q = obs.q_wxyz
        if len(q) != 4 or not _all_finite(q):
            return "non-finite attitude"
        q0, q1, q2, q3 = q
        if _norm_off(q0, q1, q2, q3) > QUAT_NORM_TOL:
            return "attitude quaternion not unit"
        why = (_vector_problem(obs.rate_frd_rad_s, 3, MAX_RATE_RAD_S, "non-finite body rates", "body rates out of range")
               or _vector_problem(obs.vel_ned_m_s, 3, MAX_SPEED_M_S, "non-finite velocity", "velocity out of range"))
        if why is not None:
            return why
        p = obs.pos_ned_m
        if p is not None and (why := _vector_problem(p, 3, MAX_POS_M, "bad position", "bad position")) is not None:
            return why
        a = obs.accel_frd_m_s2
        if a is not None and (len(a) != 3 or not _all_finite(a)):
            return "non-finite acceleration"
        bs = obs.bearings_frd
        if bs is not None:
            for b in bs:
                if len(b) != 3 or not _all_finite(b):
                    return "non-finite bearing"
                if _norm_off(b[0], b[1], b[2]) > MAX_BEARING_NORM_ERR:
                    return "bearing not unit"
    except Exception as exc:  # noqa: BLE001 - malformed objects are a verdict, not a crash
        return f"malformed sample ({type(exc).__name__})"
    return None


@dataclass(frozen=True, slots=True)
class Verdict:
    """What the watchdogs say now. `problem` is the failsafe kind, None when all is well."""

    problem: str | None            # 'link-lost' | 'telemetry-stale' | 'target-lost' | None
    message: str = ""


_ALL_WELL = Verdict(None)   # frozen, so one instance serves every check that finds nothing


@dataclass(slots=True)
class Watchdog:
    """Freshness of the three inputs, all on one clock (s).

    telemetry_timeout_s: age of the newest good observation (arrival time on our clock).
    target_timeout_s: age of the newest sample that had the target in view.
    link_timeout_s: age of the newest MAVLink message of any kind.
    Ages are measured from `arm(now)` until the first input arrives, so a watchdog armed at
    servo start does not fire on inputs that were merely old before it was armed.
    """

    telemetry_timeout_s: float = 0.3
    target_timeout_s: float = 0.5
    link_timeout_s: float = 1.5
    last_obs_s: float | None = None
    last_target_s: float | None = None
    last_rx_s: float | None = None
    armed_s: float | None = None
    dropped: int = 0
    last_drop_reason: str = ""

    def arm(self, now_s: float) -> None:
        self.armed_s = now_s

    def note_rx(self, now_s: float) -> None:
        self.last_rx_s = now_s

    def note_dropped(self, reason: str) -> None:
        self.dropped += 1
        self.last_drop_reason = reason

    def note_observation(self, now_s: float, target_seen: bool) -> None:
        self.last_obs_s = now_s
        if target_seen:
            self.last_target_s = now_s

    def _age(self, now_s: float, t: float | None) -> float:
        ref = t if t is not None else self.armed_s
        if ref is None:
            return math.inf
        if self.armed_s is not None and ref < self.armed_s:
            ref = self.armed_s
        return now_s - ref

    def check(self, now_s: float) -> Verdict:
        """Worst problem first: a dead link explains stale telemetry, which explains a lost target."""
        a = self._age(now_s, self.last_rx_s)
        if a > self.link_timeout_s:
            return Verdict("link-lost", f"no MAVLink traffic for {a:.2f} s (limit {self.link_timeout_s:g} s)")
        a = self._age(now_s, self.last_obs_s)
        if a > self.telemetry_timeout_s:
            why = f"; {self.dropped} bad samples dropped, last: {self.last_drop_reason}" if self.dropped else ""
            return Verdict("telemetry-stale", f"no usable telemetry for {a:.2f} s (limit {self.telemetry_timeout_s:g} s){why}")
        a = self._age(now_s, self.last_target_s)
        if a > self.target_timeout_s:
            return Verdict("target-lost", f"target not seen for {a:.2f} s (limit {self.target_timeout_s:g} s)")
        return _ALL_WELL
