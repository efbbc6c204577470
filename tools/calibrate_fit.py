"""Maintainer script: fit the inner-loop constants of a flavour to its sysid recording.

Runs the bare `sitl.vehicle.Vehicle` (no MAVLink, no noise) hovering in the air, replays one
rate step per axis, and minimises the relative error of t50/t90/overshoot (Nelder-Mead on log
parameters). Prints the fitted constants to paste into sitl/flavours.py. Slow-ish (~1 min);
`tools/calibrate.py` is the check that the shipped defaults reproduce the recordings.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace

from sitl import calibration as cal
from sitl.vehicle import AxisLoop, PHYSICS_DT_S, Vehicle, VehicleParams


def step_series(vp: VehicleParams, axis: int, amp: float, secs: float,
                attitude: bool) -> tuple[list[float], list[float]]:
    """True body rate (rad/s) every 4 ms (the ATTITUDE rate of the recordings) from 0.3 s of
    hover through a step of `amp` on `axis` lasting `secs` and 0.3 s after; t = 0 at the step."""
    v = Vehicle(vp, pos_ned_m=(0.0, 0.0, -10.0))
    v.on_ground = False
    v.ground_d_m = 0.0
    v.motors_on = True
    v.thrust_state = v.hover_true
    sp = [0.0, 0.0, 0.0]
    setter = v.integrate_rates if attitude else v.set_rates
    setter((0.0, 0.0, 0.0), v.hover_true)
    for _ in range(300):
        v.step()
    sp[axis] = amp
    setter(tuple(sp), v.hover_true)
    ts, ys = [], []
    n = int((secs + 0.3) / PHYSICS_DT_S)
    for i in range(n):
        v.step()
        if i % 4 == 3:
            ts.append((i + 1) * PHYSICS_DT_S)
            ys.append(v.body.x[10 + axis])
        if i == int(secs / PHYSICS_DT_S):
            setter((0.0, 0.0, 0.0), v.hover_true)
    return ts, ys


def series_metrics(ts: list[float], ys: list[float], axis: int, amp: float, secs: float) -> dict:
    """t50/t90/overshoot/reached of a step series as sitl.calibration.rate_step defines them."""
    ys = cal._smooth(ts, ys)
    tail = 0.25 if axis == 2 else 0.0
    w = [(t, y / amp) for t, y in zip(ts, ys) if t <= secs + tail]
    wt, wy = [t for t, _ in w], [y for _, y in w]
    inside = [y for t, y in w if t <= secs]
    return {"t50_s": cal._crossing(wt, wy, 0.5), "t90_s": cal._crossing(wt, wy, 0.9),
            "overshoot": max(wy) - 1.0, "reached": max(inside)}


def step_metrics(vp: VehicleParams, axis: int, amp: float, secs: float, attitude: bool) -> dict:
    ts, ys = step_series(vp, axis, amp, secs, attitude)
    return series_metrics(ts, ys, axis, amp, secs)


def nelder_mead(f, x0, step=0.3, iters=150):
    n = len(x0)
    pts = [list(x0)] + [[x0[j] + (step if j == i else 0.0) for j in range(n)] for i in range(n)]
    vals = [f(p) for p in pts]
    for _ in range(iters):
        order = sorted(range(n + 1), key=lambda i: vals[i])
        pts = [pts[i] for i in order]
        vals = [vals[i] for i in order]
        c = [sum(p[j] for p in pts[:-1]) / n for j in range(n)]
        xr = [c[j] + (c[j] - pts[-1][j]) for j in range(n)]
        fr = f(xr)
        if fr < vals[0]:
            xe = [c[j] + 2 * (c[j] - pts[-1][j]) for j in range(n)]
            fe = f(xe)
            pts[-1], vals[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < vals[-2]:
            pts[-1], vals[-1] = xr, fr
        else:
            xc = [c[j] + 0.5 * (pts[-1][j] - c[j]) for j in range(n)]
            fc = f(xc)
            if fc < vals[-1]:
                pts[-1], vals[-1] = xc, fc
            else:
                for i in range(1, n + 1):
                    pts[i] = [pts[0][j] + 0.5 * (pts[i][j] - pts[0][j]) for j in range(n)]
                    vals[i] = f(pts[i])
    i = min(range(n + 1), key=lambda i: vals[i])
    return pts[i], vals[i]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("autopilot", choices=("px4", "ardupilot"))
    ap.add_argument("--iters", type=int, default=120)
    args = ap.parse_args(argv)
    from sitl.flavours import flavour
    fl = flavour(args.autopilot)
    base = fl.vehicle
    rec = cal.load_recording(args.autopilot)
    attitude = args.autopilot == "ardupilot"
    names = ("kp_1_s", "k_att_1_s", "tau_motor_s", "slew_rad_s2", "acc_max_rad_s2") if attitude \
        else ("kp_1_s", "ki_1_s2", "tau_motor_s", "acc_max_rad_s2")
    delay = base.setpoint_delay_s
    for (name, axis, _), axname in zip(cal.STEPS, ("roll", "pitch", "yaw")):
        ev = next(e for e in rec["events"] if e["name"] == name)
        target = cal.rate_step(rec, name)
        # the recorded peak includes gyro noise (smoothed over ~3 samples; the largest of
        # ~5 samples near the peak sits ~1.16 sigma up): fit the noise-free loop to the rest
        sigma = base.gyro_noise_std_rad_s[axis] / math.sqrt(3.0) / abs(ev["rates"][axis])
        target["overshoot"] -= 1.16 * sigma
        target["reached"] -= 1.16 * sigma
        a0: AxisLoop = getattr(base, axname)

        def params(x):
            kw = {k: math.exp(v) for k, v in zip(names, x)}
            return replace(base, **{axname: replace(a0, **kw)})

        def cost(x):
            m = step_metrics(params(x), axis, ev["rates"][axis], ev["secs"], attitude)
            c = 0.0
            for k in ("t50_s", "t90_s"):
                if math.isfinite(target[k]):
                    c += ((m[k] - target[k]) / target[k]) ** 2 if math.isfinite(m[k]) else 4.0
                elif math.isfinite(m[k]):
                    c += 1.0
            c += ((m["overshoot"] - target["overshoot"]) / 0.05) ** 2 * 0.2
            c += ((m["reached"] - target["reached"]) / 0.05) ** 2 * 0.2
            return c

        x0 = [math.log(max(1e-3, getattr(a0, k))) if math.isfinite(getattr(a0, k)) else math.log(200.0)
              for k in names]
        x, v = nelder_mead(cost, x0, iters=args.iters)
        fitted = {k: round(math.exp(val), 4) for k, val in zip(names, x)}
        got = step_metrics(params(x), axis, ev["rates"][axis], ev["secs"], attitude)
        print(f"{axname}: cost {v:.4f} {fitted}")
        print(f"   noise-corrected target {({k: round(t, 3) for k, t in target.items()})}")
        print(f"   got    {({k: round(t, 3) for k, t in got.items()})}")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
