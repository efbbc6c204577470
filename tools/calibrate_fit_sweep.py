"""Maintainer script: fit a flavour's roll/pitch rate loops to its recorded sine sweep AND its
recorded rate steps at once, and print the constants to paste into sitl/flavours.py.

    python tools/calibrate_fit_sweep.py px4|ardupilot [--iters 800] [--restarts 3] [--seed 0]

Model of one axis of sitl.vehicle (small signal, per body axis, s = Laplace variable):
  rate loop   Hr = (kp s + ki) / (tau s^3 + (1 + kd) s^2 + kp s + ki)      (PID on a motor lag)
  attitude    H  = Hr (s + k_att) / (s + Hr k_att)   (ArduPilot: target integrated from rates)
  request     1 / (input_tc s + 1), and exp(-s (setpoint_delay + structural)) where structural
              is the SITL's own latency as the sweep client sees it: half the 100 Hz setpoint
              period (the autopilot holds a setpoint until the next; both flavours apply a
              setpoint when it arrives) less 0.5 ms for the 1 kHz physics step (checked against
              noise-free sweeps through the SITL: within 0.4 deg at every frequency).
The frequency part of the cost uses this closed form against sitl/data/sysid/*-sweep.json.gz
analysed by sitl.calibration_sweep.analyse; the step part runs the bare sitl.vehicle.Vehicle
(tools/calibrate_fit.py step_series), adds the flavour's gyro noise to the sampled rate for
--noise-seeds seeded draws and averages the figures (the recorded figures include the real
gyro's noise, which raises the overshoot peak by ~0.1-0.17 on PX4 roll), against the recorded
figures as they are.
Each term is (error / tolerance)^2 with the issue's tolerances (gain 0.1, phase 5 deg, t50/t90
20 %, overshoot 0.10); the sum of their 4th powers keeps every term under 1 when it can.
Nelder-Mead on log parameters, restarts from seeded random perturbations (deterministic).
Check the result with tools/calibrate_sweep.py and tools/calibrate.py (the MAVLink path).
"""

from __future__ import annotations

import argparse
import math
import random
import sys
from dataclasses import replace

import numpy as np

from calibrate_fit import nelder_mead, series_metrics, step_series
from sitl import calibration as cal
from sitl import calibration_sweep as cs
from sitl.flavours import flavour
from sitl.vehicle import AxisLoop, VehicleParams

STRUCTURAL_DELAY_S = {"px4": 0.5 / cs.SETPOINT_HZ - 0.0005, "ardupilot": 0.5 / cs.SETPOINT_HZ - 0.0005}
AXIS_NAMES = {"px4": ("kp_1_s", "ki_1_s2", "kd", "tau_motor_s", "input_tc_s"),
              "ardupilot": ("kp_1_s", "ki_1_s2", "tau_motor_s", "input_tc_s", "slew_rad_s2")}


def response(a: AxisLoop, delay_s: float, f_hz: np.ndarray, attitude: bool) -> np.ndarray:
    """Complex frequency response of one axis (see module docstring)."""
    s = 2j * np.pi * f_hz
    hr = (a.kp_1_s * s + a.ki_1_s2) / (a.tau_motor_s * s ** 3 + (1 + a.kd) * s ** 2 + a.kp_1_s * s + a.ki_1_s2)
    if attitude:
        hr = hr * (s + a.k_att_1_s) / (s + hr * a.k_att_1_s)
    return hr * np.exp(-s * delay_s) / (a.input_tc_s * s + 1.0)


def noisy_step(vp: VehicleParams, axis: int, amp: float, secs: float, attitude: bool,
               seeds: int) -> dict[str, float]:
    """Mean step figures over `seeds` draws of the flavour's gyro noise (seeded: 0..seeds-1)."""
    ts, ys = step_series(vp, axis, amp, secs, attitude)
    sd = vp.gyro_noise_std_rad_s[axis]
    if sd <= 0.0 or seeds <= 0:
        return series_metrics(ts, ys, axis, amp, secs)
    y = np.asarray(ys)
    runs = [series_metrics(ts, list(y + np.random.default_rng(k).normal(0.0, sd, y.size)), axis, amp, secs)
            for k in range(seeds)]
    return {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("autopilot", choices=("px4", "ardupilot"))
    ap.add_argument("--iters", type=int, default=800)
    ap.add_argument("--restarts", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise-seeds", type=int, default=12)
    ap.add_argument("--step-margin", type=float, default=0.75,
                    help="aim the step figures at this fraction of their tolerance (the recorded "
                         "PX4 roll figures are single noisy draws; seeds spread ~+-0.25 tol)")
    ap.add_argument("--freq-margin", type=float, default=0.8, help="the same for the phase")
    ap.add_argument("--gain-margin", type=float, default=0.8,
                    help="the same for the gain: tight, because a client that feeds the measured rate "
                         "back (the lead mapping) sees 1 - H, which a gain of 1.09 instead of 1.04 at "
                         "1 Hz changes a lot")
    ap.add_argument("--no-steps", action="store_true", help="fit the sweep only")
    args = ap.parse_args(argv)
    name = args.autopilot
    attitude = name == "ardupilot"
    base: VehicleParams = flavour(name).vehicle
    freq = cs.analyse(cs.load_sweep(name))
    rec = cal.load_recording(name)
    names = AXIS_NAMES[name]
    targets = []
    for (step, axis, _), axname in zip(cal.STEPS[:2], ("roll", "pitch")):
        ev = next(e for e in rec["events"] if e["name"] == step)
        t = cal.rate_step(rec, step)
        fr = [r for r in freq if r["axis"] == axis]
        targets.append((axname, axis, ev, t, np.array([r["f_hz"] for r in fr]),
                        np.array([r["gain"] for r in fr]), np.array([r["phase_deg"] for r in fr])))

    def unpack(x: list[float]) -> VehicleParams:
        v = [math.exp(c) for c in x]
        kw = {"setpoint_delay_s": v[0]}
        for i, (axname, *_rest) in enumerate(targets):
            kw[axname] = replace(getattr(base, axname), **dict(zip(names, v[1 + i * len(names):])))
        return replace(base, **kw)

    def terms(vp: VehicleParams, fm: float = args.freq_margin, sm: float = args.step_margin,
              gm: float = args.gain_margin) -> list[tuple[str, float]]:
        """(name, error / (tolerance x margin)) of every figure."""
        out = []
        for axname, axis, ev, t, f, g, ph in targets:
            a = getattr(vp, axname)
            h = response(a, vp.setpoint_delay_s + STRUCTURAL_DELAY_S[name], f, attitude)
            mph = np.degrees(np.unwrap(np.angle(h)))
            for fi, gi, pi, hi, mi in zip(f, g, ph, np.abs(h), mph):
                out.append((f"{axname} {fi:g} Hz gain", (hi - gi) / cs.GAIN_TOL / gm))
                out.append((f"{axname} {fi:g} Hz phase", ((mi - pi + 180) % 360 - 180) / cs.PHASE_TOL_DEG / fm))
            if args.no_steps:
                continue
            m = noisy_step(vp, axis, ev["rates"][axis], ev["secs"], attitude, args.noise_seeds)
            for k in ("t50_s", "t90_s"):
                e = (m[k] - t[k]) / (0.2 * t[k]) if math.isfinite(m[k]) else 5.0
                out.append((f"{axname} step {k}", e / sm))
            out.append((f"{axname} step overshoot", (m["overshoot"] - t["overshoot"]) / 0.10 / sm))
        return out

    def cost(x: list[float]) -> float:
        if any(c > 6.0 or c < -12.0 for c in x):
            return 1e12
        try:
            return sum(e ** 4 + 0.1 * e * e for _, e in terms(unpack(x)))
        except (OverflowError, ValueError, ZeroDivisionError):
            return 1e12

    def log0(a: AxisLoop, k: str) -> float:
        v = getattr(a, k)
        return math.log(v if math.isfinite(v) and v > 0 else {"kd": 0.01, "input_tc_s": 0.01, "ki_1_s2": 1.0,
                                                              "slew_rad_s2": 100.0}.get(k, 1.0))

    x0 = [math.log(max(base.setpoint_delay_s, 1e-3))]
    for axname, *_ in targets:
        x0 += [log0(getattr(base, axname), k) for k in names]
    rng = random.Random(args.seed)
    best = (x0, cost(x0))
    for r in range(args.restarts):
        start = best[0] if r == 0 else [c + rng.gauss(0.0, 0.4) for c in best[0]]
        x, v = nelder_mead(cost, start, step=0.3, iters=args.iters)
        x, v = nelder_mead(cost, x, step=0.1, iters=args.iters // 2)
        print(f"restart {r}: cost {v:.3f}", file=sys.stderr)
        if v < best[1]:
            best = (x, v)
    vp = unpack(best[0])
    print(f"cost {best[1]:.4f}\nsetpoint_delay_s={vp.setpoint_delay_s:.4f},")
    for axname, *_ in targets:
        a = getattr(vp, axname)
        print(f"{axname}=AxisLoop(" + ", ".join(f"{k}={getattr(a, k):.4g}" for k in names) + ", ...)")
    for k, e in terms(vp, 1.0, 1.0, 1.0):
        print(f"  {k:28s} {e:+6.2f} x tol {'' if abs(e) <= 1 else ' OUT'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
