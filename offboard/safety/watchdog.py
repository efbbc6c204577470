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


def _finite(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


_isfinite = math.isfinite


def observation_problem(obs: Observation) -> str | None:
    """None when the sample is usable, else a short reason ('non-finite velocity', ...).

    Hot path (every sample of every flight): the usual sample, plain float tuples as the
    links build them, is judged by _plain_problem with the checks written out; anything else
    (ints, numpy, lists, malformed objects) by _generic_problem. Both apply the same checks in
    the same order with the same bounds, so the verdict and its reason are the same."""
    try:
        verdict = _plain_problem(obs)
    except Exception:  # noqa: BLE001 - an odd object: the generic checks give the verdict
        verdict = _NOT_PLAIN
    return _generic_problem(obs) if verdict is _NOT_PLAIN else verdict


_NOT_PLAIN: str = object()  # type: ignore[assignment]  # sentinel: not plain floats, ask the generic checks


def _plain_problem(obs: Observation) -> str | None:
    """_generic_problem for a sample of plain float tuples, else _NOT_PLAIN. Float for float
    the same arithmetic as _generic_problem (sum() starts at int 0, and 0 + x == x; max(...) > M
    of finite values is any(... > M))."""
    fin = _isfinite
    t, q, r, v = obs.t_s, obs.q_wxyz, obs.rate_frd_rad_s, obs.vel_ned_m_s
    if (type(t) is not float or type(q) is not tuple or len(q) != 4 or type(r) is not tuple or len(r) != 3
            or type(v) is not tuple or len(v) != 3):
        return _NOT_PLAIN
    q0, q1, q2, q3 = q
    r0, r1, r2 = r
    v0, v1, v2 = v
    if not (type(q0) is float and type(q1) is float and type(q2) is float and type(q3) is float
            and type(r0) is float and type(r1) is float and type(r2) is float
            and type(v0) is float and type(v1) is float and type(v2) is float):
        return _NOT_PLAIN
    if not fin(t) or t < 0.0:
        return "non-finite or negative time stamp"
    if not (fin(q0) and fin(q1) and fin(q2) and fin(q3)):
        return "non-finite attitude"
    if abs(math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3) - 1.0) > QUAT_NORM_TOL:
        return "attitude quaternion not unit"
    if not (fin(r0) and fin(r1) and fin(r2)):
        return "non-finite body rates"
    if abs(r0) > MAX_RATE_RAD_S or abs(r1) > MAX_RATE_RAD_S or abs(r2) > MAX_RATE_RAD_S:
        return "body rates out of range"
    if not (fin(v0) and fin(v1) and fin(v2)):
        return "non-finite velocity"
    if abs(v0) > MAX_SPEED_M_S or abs(v1) > MAX_SPEED_M_S or abs(v2) > MAX_SPEED_M_S:
        return "velocity out of range"
    p = obs.pos_ned_m
    if p is not None:
        if type(p) is not tuple or len(p) != 3:
            return _NOT_PLAIN
        p0, p1, p2 = p
        if not (type(p0) is float and type(p1) is float and type(p2) is float):
            return _NOT_PLAIN
        if (not (fin(p0) and fin(p1) and fin(p2))
                or abs(p0) > MAX_POS_M or abs(p1) > MAX_POS_M or abs(p2) > MAX_POS_M):
            return "bad position"
    a = obs.accel_frd_m_s2
    if a is not None:
        if type(a) is not tuple or len(a) != 3:
            return _NOT_PLAIN
        a0, a1, a2 = a
        if not (type(a0) is float and type(a1) is float and type(a2) is float):
            return _NOT_PLAIN
        if not (fin(a0) and fin(a1) and fin(a2)):
            return "non-finite acceleration"
    bs = obs.bearings_frd
    if bs is not None:
        if type(bs) is not tuple and type(bs) is not list:
            return _NOT_PLAIN
        for b in bs:
            if type(b) is not tuple or len(b) != 3:
                return _NOT_PLAIN
            b0, b1, b2 = b
            if not (type(b0) is float and type(b1) is float and type(b2) is float):
                return _NOT_PLAIN
            if not (fin(b0) and fin(b1) and fin(b2)):
                return "non-finite bearing"
            if abs(math.sqrt(b0 * b0 + b1 * b1 + b2 * b2) - 1.0) > MAX_BEARING_NORM_ERR:
                return "bearing not unit"
    return None


def _generic_problem(obs: Observation) -> str | None:
    """observation_problem for any object (the reference the plain-float path must equal)."""
    try:
        if not _finite(obs.t_s) or obs.t_s < 0.0:
            return "non-finite or negative time stamp"
        q = obs.q_wxyz
        if len(q) != 4 or not all(_finite(c) for c in q):
            return "non-finite attitude"
        if abs(math.sqrt(sum(c * c for c in q)) - 1.0) > QUAT_NORM_TOL:
            return "attitude quaternion not unit"
        r = obs.rate_frd_rad_s
        if len(r) != 3 or not all(_finite(c) for c in r):
            return "non-finite body rates"
        if max(abs(c) for c in r) > MAX_RATE_RAD_S:
            return "body rates out of range"
        v = obs.vel_ned_m_s
        if len(v) != 3 or not all(_finite(c) for c in v):
            return "non-finite velocity"
        if max(abs(c) for c in v) > MAX_SPEED_M_S:
            return "velocity out of range"
        if obs.pos_ned_m is not None:
            p = obs.pos_ned_m
            if len(p) != 3 or not all(_finite(c) for c in p) or max(abs(c) for c in p) > MAX_POS_M:
                return "bad position"
        if obs.accel_frd_m_s2 is not None:
            a = obs.accel_frd_m_s2
            if len(a) != 3 or not all(_finite(c) for c in a):
                return "non-finite acceleration"
        if obs.bearings_frd is not None:
            for b in obs.bearings_frd:
                if len(b) != 3 or not all(_finite(c) for c in b):
                    return "non-finite bearing"
                if abs(math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]) - 1.0) > MAX_BEARING_NORM_ERR:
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
