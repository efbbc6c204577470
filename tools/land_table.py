"""The landing table: each flavour's preset landed (`sim --land`) from the standard start and
every start of the grid, with the hover parameter 10 % low, exact and 10 % high, judged by the
SITL's truth. One markdown row per start, each cell the touchdown error (cm, horizontal, from
the pad centre), the vertical speed at touchdown (m/s) and the outcome where it is not
`landed`, with a bounce or a vehicle left armed marked; then per flavour the p90 of the error,
the largest speed, bounces and disarms. docs/landing.md holds its output.

Run: python tools/land_table.py [--autopilot px4|ardupilot] [--workers N] [--touchdown own|autopilot].
Lockstep, deterministic (seed 0); ArduPilot's 40 s boot is shortened to 2 s.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from offboard.config import load_config  # noqa: E402
from sitl.harness.missions import GRID_STARTS, STANDARD_START, fly_landing  # noqa: E402
from sitl.estimate_error import MODES  # noqa: E402
from sitl.harness.estimate_stats import quantile  # noqa: E402
from sitl.options import SimOptions  # noqa: E402

FLAVOURS = ("px4", "ardupilot")
HOVER_ERRORS = (-0.10, 0.0, 0.10)
BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}
KEYS = ("outcome", "touchdown_error_m", "touchdown_speed_m_s", "bounced", "disarmed", "touchdown_by",
        "position_messages")


def fly(job: tuple) -> dict:
    autopilot, start, hover, touchdown, gps, errors = job
    cfg = load_config(autopilot=autopilot)
    if touchdown != cfg.land.touchdown:
        cfg = cfg.replace(land={"touchdown": touchdown})
    # without a GPS the EKF aligns on its own short boot (sitl.nogps): no position delay to shorten
    boot = dict(BOOT[autopilot] if gps else {"gps": False}, estimate_errors=errors)
    s = fly_landing(cfg, autopilot, start, hover_error=hover, **boot)
    return {k: s.get(k) for k in KEYS}


def cell(r: dict) -> str:
    err, v = r["touchdown_error_m"], r["touchdown_speed_m_s"]
    text = f"{'-' if err is None else f'{100 * err:.1f}'}, {'-' if v is None else f'{v:.2f}'}"
    if r["bounced"]:
        text += " bounce"
    if not r["disarmed"]:
        text += " armed"
    return text if r["outcome"] == "landed" else f"{text} ({r['outcome']})"


def bound_table(autopilot: str) -> None:
    """Per height of the gain check: the profile's speed v, the moving reference's gain
    g = max(0, d ln a_j/dt) + |d ln Q/dh| v and the frozen law's rate c = (k1/m) x the quadratic
    form's smallest eigenvalue (offboard/control/DERIVATION.md section 11): g < c certifies."""
    import math

    from offboard.runtime.descent import FeatureScaling, check_profile, descent_speed, nominal_q_diag
    from offboard.runtime.landing import profile_params

    cfg = load_config(autopilot=autopilot)
    g = cfg.gains
    base = (1.0, 1.0, g.depth_gain) if g.feature == "conditioned" else (1.0, 1.0, 1.0)
    fs = FeatureScaling(cfg.target.points_m, cfg.weights, cfg.desired.position_m, base)
    p, dh = profile_params(cfg), 1e-4
    print(f"| {autopilot}: height m | v m/s | g 1/s | c 1/s | certified |\n|---|---|---|---|---|")
    for h, rep in check_profile(cfg.gain_check_params(), p):
        v = descent_speed(p, h)
        q0, q1 = nominal_q_diag(fs.points, fs.weights, fs.pose(h)), nominal_q_diag(fs.points, fs.weights, fs.pose(h + dh))
        a0, a1 = fs.cond(h), fs.cond(h + dh)
        dlnq = max(abs(math.log(b / a)) / dh for a, b in zip(q0, q1))
        da = max(0.0, max(-math.log(y / x) / dh * v for x, y in zip(a0, a1)))
        gain, c = da + dlnq * v, rep.qform_min_eig * g.k1 / cfg.vehicle.mass_kg
        print(f"| {h:.2f} | {v:.2f} | {gain:.3f} | {c:.3f} | {'yes' if gain < c else 'no'} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--autopilot", choices=FLAVOURS, action="append", help="a flavour (repeatable; default: both)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--touchdown", choices=("own", "autopilot"), default="own",
                    help="land.touchdown: our detector and disarm, or the autopilot's LAND for the last part")
    ap.add_argument("--no-gps", dest="gps", action="store_false",
                    help="the flavours without GPS (as offboard sim --no-gps): arm in the rate mode, climb on baro")
    ap.add_argument("--estimate-errors", choices=MODES, default=SimOptions.estimate_errors,
                    help="how the SITL's estimate errs (sitl.estimate_error; default: the SITL's own)")
    ap.add_argument("--bound", action="store_true",
                    help="print the descent's stability bound per height instead of flying")
    args = ap.parse_args(argv)
    if args.bound:
        for autopilot in args.autopilot or FLAVOURS:
            bound_table(autopilot)
        return 0
    starts = [STANDARD_START] + GRID_STARTS
    print(f"land.touchdown = {args.touchdown}{'' if args.gps else '; no GPS'}; estimate errors {args.estimate_errors}; "
          "cells: touchdown error cm, vertical speed m/s\n")
    print("| flavour | start N, E, D (m) | " + " | ".join(f"hover {h:+.0%}" for h in HOVER_ERRORS) + " |")
    print("|---|---|" + "---|" * len(HOVER_ERRORS))
    totals = []
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        for autopilot in args.autopilot or FLAVOURS:
            jobs = [(autopilot, s, h, args.touchdown, args.gps, args.estimate_errors) for s in starts for h in HOVER_ERRORS]
            rows = list(pool.map(fly, jobs))
            for i, start in enumerate(starts):
                cells = [cell(r) for r in rows[3 * i:3 * i + 3]]
                print(f"| {autopilot} | {start[0]:+.2f}, {start[1]:+.2f}, {start[2]:+.2f} | " + " | ".join(cells) + " |",
                      flush=True)
            totals.append((autopilot, rows))
    print()
    for autopilot, rows in totals:
        errs = [r["touchdown_error_m"] for r in rows if r["touchdown_error_m"] is not None]
        speeds = [r["touchdown_speed_m_s"] for r in rows if r["touchdown_speed_m_s"] is not None]
        landed = sum(r["outcome"] == "landed" for r in rows)
        print(f"{autopilot}: {landed}/{len(rows)} landed, touchdown error p90 {100 * (quantile(errs, 0.9) if errs else float('nan')):.1f} cm "
              f"(max {100 * max(errs, default=float('nan')):.1f}), speed max {max(speeds, default=float('nan')):.2f} m/s, "
              f"{sum(bool(r['bounced']) for r in rows)} bounced, {sum(bool(r['disarmed']) for r in rows)} disarmed, "
              f"position messages max {max((r['position_messages'] or 0) for r in rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
