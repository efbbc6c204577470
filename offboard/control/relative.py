"""The camera's translational state relative to the target, from the bearings and the IMU.

`[estimator] velocity`:
- "autopilot": the law takes the autopilot's velocity (LOCAL_POSITION_NED) as it is;
- "vision": a Kalman filter on the position relative to the target that the bearings give
  (the target's points are metric), driven by the IMU's specific force rotated to NED;
- "fused": the same, plus the autopilot's velocity as a measurement of v + b with its own
  bias b (a random walk), so a wandering autopilot estimate no longer moves the equilibrium.

Position fix: each bearing p_i (FRD) is the line through the camera xi with direction
n_i = R p_i; the least-squares point of the lines through the known points Pbar_i is
xi = (sum pi_i)^-1 sum pi_i Pbar_i, pi_i = I - n_i n_i^T (needs two non-parallel bearings).
The three NED axes share every model (isotropic noise), so the filter is three independent
filters on (p, v, b) with one 3x3 covariance between them. ESTIMATOR.md section 4 says what is observable and why the
Lyapunov result survives. The camera is taken at the body origin (its lever arm is ignored).

Capture time: a camera's fix belongs to the frame's exposure, which the runtime learns a
latency later. The filter state is therefore kept at the time of its newest fix, with the IMU
segments since then buffered: a new fix (`capture = (t_capture_s, NED bearings)`) advances
the state through the buffer to its own time and is fused there, once per frame; the velocity
the law takes is that state carried forward through the rest of the buffer to now. Bearings
without a capture time (a camera without latency) are a fix at the observation's time.

Pure: plain floats, no clock; times from the observations. Never raises on bad input.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from offboard.types import Mat3, Vec3

GRAVITY_M_S2 = 9.80665
MAX_SPEED_M_S = 20.0          # the estimate is held inside this (a bound, not a model)
IMU_STALE_S = 0.2             # no specific force for this long: predict with gravity balanced
GATE_SIGMA = 4.0              # a position fix this far off the prediction is clipped to it
# the prior on the starting velocity (the autopilot's): a wide one lets the first fixes throw the
# velocity, and the law with it, about at engagement; a narrow one keeps the autopilot's error
# for longer (its recorded error is a few tenths of a m/s)
INIT_VEL_STD_M_S = 0.2
MAX_LAG_S = 0.5               # a fix captured longer ago than this is dropped; the state lags at most this
MAX_STEP_S = 0.5              # one prediction step spans at most this (a gap in the samples is not flown through)
IDENTITY: Mat3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class RelativeParams:
    """mode: "autopilot" | "vision" | "fused". vision_noise_m: position fix noise (1 sigma, m);
    accel_noise_m_s2: specific-force noise (1 sigma of the process, m/s^2 per sqrt(Hz));
    autopilot_noise_m_s / bias_walk_m_s: the autopilot velocity's noise and the random walk of
    its bias (per sqrt(s))."""

    mode: str = "autopilot"
    vision_noise_m: float = 0.05
    accel_noise_m_s2: float = 0.5
    autopilot_noise_m_s: float = 0.1
    bias_walk_m_s: float = 0.05


def position_fix(R: Mat3, bearings_frd: Sequence[Vec3 | None], points_ned_m: Sequence[Vec3]) -> Vec3 | None:
    """The camera's NED position relative to the target centre from its bearings, or None
    (fewer than two usable bearings, or all of them nearly parallel)."""
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    b0 = b1 = b2 = 0.0
    used = 0
    for p, P in zip(bearings_frd, points_ned_m):
        if p is None:
            continue
        x, y, z = p
        n0 = R[0] * x + R[1] * y + R[2] * z
        n1 = R[3] * x + R[4] * y + R[5] * z
        n2 = R[6] * x + R[7] * y + R[8] * z
        nn = n0 * n0 + n1 * n1 + n2 * n2
        if not (0.5 < nn < 2.0):    # not a unit vector (or not finite): skip it
            continue
        n0, n1, n2 = n0 / math.sqrt(nn), n1 / math.sqrt(nn), n2 / math.sqrt(nn)
        p00, p01, p02 = 1.0 - n0 * n0, -n0 * n1, -n0 * n2
        p11, p12, p22 = 1.0 - n1 * n1, -n1 * n2, 1.0 - n2 * n2
        a00 += p00; a01 += p01; a02 += p02; a11 += p11; a12 += p12; a22 += p22  # noqa: E702
        b0 += p00 * P[0] + p01 * P[1] + p02 * P[2]
        b1 += p01 * P[0] + p11 * P[1] + p12 * P[2]
        b2 += p02 * P[0] + p12 * P[1] + p22 * P[2]
        used += 1
    if used < 2:
        return None
    # symmetric 3x3 solve by cofactors; refuse a near-singular system (parallel lines)
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    if not det > 1e-9:
        return None
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    out = ((c00 * b0 + c01 * b1 + c02 * b2) / det, (c01 * b0 + c11 * b1 + c12 * b2) / det,
           (c02 * b0 + c12 * b1 + c22 * b2) / det)
    return out if all(math.isfinite(v) for v in out) else None


class RelativeEstimator:
    """Per NED axis a Kalman filter on (p, v, b) at the time of its newest fix (t_s), and the
    IMU segments since (end time, NED acceleration, process noise, autopilot velocity);
    velocity() is what the law uses (m/s, NED, now)."""

    __slots__ = ("p", "points", "x", "P", "t_s", "acc_ned", "t_acc_s", "fixes", "segments", "dv")

    def __init__(self, params: RelativeParams, points_ned_m: Sequence[Vec3]):
        self.p = params
        self.points = tuple(points_ned_m)
        self.reset()

    def reset(self) -> None:
        self.x: list[list[float]] | None = None       # per axis [p, v, b]
        self.P: list[float] = []
        self.t_s: float | None = None
        self.acc_ned: Vec3 = (0.0, 0.0, 0.0)
        self.t_acc_s: float | None = None
        self.fixes = 0
        self.segments: deque = deque()
        self.dv: list[float] = [0.0, 0.0, 0.0]    # the buffered segments' velocity change (m/s)

    def velocity(self, fallback_ned_m_s: Vec3) -> Vec3:
        """The estimated velocity now, or fallback until the first position fix has arrived."""
        x = self.x
        if x is None:
            return fallback_ned_m_s
        dv = self.dv
        return (_clamp(x[0][1] + dv[0]), _clamp(x[1][1] + dv[1]), _clamp(x[2][1] + dv[2]))

    def update(self, t_s: float, R: Mat3, accel_frd_m_s2: Vec3 | None, bearings_frd, vel_ned_m_s: Vec3,
               capture=None) -> None:
        """One observation at t_s: its specific force extends the buffer to t_s; the fix, from
        capture = (t_capture_s, NED bearings) when given, else from bearings_frd at t_s, is fused
        at its own time."""
        try:
            self._update(t_s, R, accel_frd_m_s2, bearings_frd, vel_ned_m_s, capture)
        except Exception:  # noqa: BLE001 - per-tick code never raises; start over
            self.reset()

    def _update(self, t_s, R, acc, bearings, vel, capture) -> None:
        if not math.isfinite(t_s):
            return
        if acc is not None and all(math.isfinite(a) for a in acc):
            # a = R f + g e3 (NED)
            self.acc_ned = (R[0] * acc[0] + R[1] * acc[1] + R[2] * acc[2],
                            R[3] * acc[0] + R[4] * acc[1] + R[5] * acc[2],
                            R[6] * acc[0] + R[7] * acc[1] + R[8] * acc[2] + GRAVITY_M_S2)
            self.t_acc_s = t_s
        if capture is not None:
            t_fix, ned = capture
            ok = ned is not None and t_s - MAX_LAG_S <= t_fix <= t_s   # (False for a NaN time)
            fix = position_fix(IDENTITY, ned, self.points) if ok else None
        else:
            t_fix = t_s
            fix = position_fix(R, bearings, self.points) if bearings is not None else None
        fin_vel = all(math.isfinite(v) for v in vel)
        if self.x is None:
            if fix is None:
                return
            v0 = vel if fin_vel else (0.0, 0.0, 0.0)
            self.x = [[fix[i], v0[i], 0.0] for i in range(3)]
            self.P = [self.p.vision_noise_m ** 2, 0.0, 0.0, INIT_VEL_STD_M_S ** 2, 0.0, 0.25]
            self.t_s = t_fix
            self._push(t_s, vel if fin_vel else None)
            return
        self._push(t_s, vel if fin_vel else None)
        if fix is not None and t_fix > self.t_s:
            pending = self._advance(t_fix)
            self._measure_position(fix)
            self.fixes += 1
            if pending is not None:
                self._measure_velocity(pending)
        if self.t_s < t_s - MAX_LAG_S:   # no fix for a while: the state follows the IMU alone
            pending = self._advance(t_s - MAX_LAG_S)
            if pending is not None:
                self._measure_velocity(pending)
        for xi in self.x:
            xi[1] = _clamp(xi[1])
        self._sum_segments()
        if not all(math.isfinite(v) for xi in self.x for v in xi):
            self.reset()

    def _push(self, t_end: float, vel) -> None:
        """The IMU segment from the last one's end (or the state's time) to t_end: the newest
        specific force, or without the IMU a constant-velocity model with a larger process noise."""
        segs = self.segments
        start = segs[-1][0] if segs else self.t_s
        if not t_end > start:
            return
        stale = self.t_acc_s is None or t_end - self.t_acc_s > IMU_STALE_S
        a = (0.0, 0.0, 0.0) if stale else self.acc_ned
        q = self.p.accel_noise_m_s2 ** 2 * (25.0 if stale else 1.0)
        segs.append((t_end, a, q, vel if self.p.mode == "fused" else None))

    def _advance(self, t: float):
        """Predict the state through the buffered segments to t (fused: with the autopilot's
        velocity at each segment's end). Returns the velocity measurement of a segment that
        ends exactly at t, to be fused after the fix of that time."""
        segs = self.segments
        pending = None
        while segs and segs[0][0] <= t:
            if pending is not None:
                self._measure_velocity(pending)
            end, a, q, pending = segs.popleft()
            dt = end - self.t_s
            if dt > 0.0:
                self._predict(min(dt, MAX_STEP_S), a, q)
            self.t_s = end
        if segs and t > self.t_s:
            if pending is not None:
                self._measure_velocity(pending)
                pending = None
            _, a, q, _ = segs[0]
            self._predict(min(t - self.t_s, MAX_STEP_S), a, q)
            self.t_s = t
        return pending

    def _sum_segments(self) -> None:
        """dv: the velocity change over the buffered segments (the state carried to now)."""
        start = self.t_s
        d0 = d1 = d2 = 0.0
        for end, a, _, _ in self.segments:
            h = min(end - start, MAX_STEP_S)
            d0 += a[0] * h
            d1 += a[1] * h
            d2 += a[2] * h
            start = end
        self.dv = [d0, d1, d2]

    # One covariance for the three axes, upper triangle [Ppp, Ppv, Ppb, Pvv, Pvb, Pbb]: the axes
    # share the model, the noises, the start and every measurement's timing, so their
    # covariances are equal (gating clips the innovation, not the gain) and one update serves all.
    def _predict(self, dt: float, a: Vec3, q: float) -> None:
        h = 0.5 * dt * dt
        for xi, ai in zip(self.x, a):
            xi[0] += xi[1] * dt + h * ai
            xi[1] += ai * dt
        pp, pv, pb, vv, vb, bb = self.P
        # F = [[1, dt, 0], [0, 1, 0], [0, 0, 1]]; white acceleration noise q (m^2/s^3)
        self.P = [pp + 2 * dt * pv + dt * dt * vv + q * dt ** 3 / 3.0, pv + dt * vv + q * h, pb + dt * vb,
                  vv + q * dt, vb, bb + self.p.bias_walk_m_s ** 2 * dt]

    def _measure_position(self, fix: Vec3) -> None:
        """A position fix (H = [1, 0, 0]); a jumping bearing moves the estimate only a little
        (the innovation clipped at GATE_SIGMA, as in estimator.py)."""
        pp, pv, pb, vv, vb, bb = self.P
        S = pp + self.p.vision_noise_m ** 2
        if not S > 0.0:
            return
        k0, k1, k2 = pp / S, pv / S, pb / S
        lim = GATE_SIGMA * math.sqrt(S)
        for xi, y in zip(self.x, fix):
            e = y - xi[0]
            e = lim if e > lim else -lim if e < -lim else e
            xi[0] += k0 * e
            xi[1] += k1 * e
            xi[2] += k2 * e
        self.P = [pp - k0 * pp, pv - k0 * pv, pb - k0 * pb, vv - k1 * pv, vb - k1 * pb, bb - k2 * pb]

    def _measure_velocity(self, vel: Vec3) -> None:
        """The autopilot's velocity as v + b (H = [0, 1, 1])."""
        pp, pv, pb, vv, vb, bb = self.P
        h0, h1, h2 = pv + pb, vv + vb, vb + bb
        S = h1 + h2 + self.p.autopilot_noise_m_s ** 2
        if not S > 0.0:
            return
        k0, k1, k2 = h0 / S, h1 / S, h2 / S
        for xi, y in zip(self.x, vel):
            e = y - xi[1] - xi[2]
            xi[0] += k0 * e
            xi[1] += k1 * e
            xi[2] += k2 * e
        self.P = [pp - k0 * h0, pv - k0 * h1, pb - k0 * h2, vv - k1 * h1, vb - k1 * h2, bb - k2 * h2]


def _clamp(v: float) -> float:
    return MAX_SPEED_M_S if v > MAX_SPEED_M_S else -MAX_SPEED_M_S if v < -MAX_SPEED_M_S else v
