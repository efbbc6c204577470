"""`offboard tune --autopilot px4|ardupilot [--config F]`: search gains on the in-process SITL.

Candidates come from a grid around the autopilot's preset; only those that pass the gain
checker (Theorem 1 / quadratic form / time scales against that autopilot's measured rate
loop) are flown. Each is flown in lockstep on the calibrated SITL flavour from a few starts;
the fastest worst-case settle with every flight converged and the peak tilt under --max-tilt
wins. Prints a ranked table and a TOML fragment to paste into a config.
"""

from __future__ import annotations

import argparse
import itertools
import math
import random
import sys

from offboard.commands import common as cs
from offboard.config import Config, toml_value, load_config
from offboard.errors import ConfigError
from offboard.control.gains import SCHEDULE_ADAPT_FRACTION

STARTS = ((1.5, -1.0, -3.0), (-1.8, 1.2, -2.5), (0.8, 1.8, -3.5))
# sim seconds from boot to the EKF's position on ArduPilot (40 s by default, like the real one):
# tuning flies the servo, not the boot, so every candidate's flights boot in 2 s
BOOT_POSITION_DELAY_S = 2.0
# Around both presets (PX4 k 0.8, 3, 3, 5, lead 0.15 s; ArduPilot k 1, 3, 6, 6, lead 0.08 s):
# k3 and k4 apart, and the lead mapping's lead_s about the base's own (it is set by the
# autopilot's loop delay: 0.15 s for PX4, 0.08 s for ArduPilot), which moves the phase margin
# through that loop more than any gain (offboard/control/DERIVATION.md section 8)
GRID = {
    "feature": ("conditioned", "centroid"),
    "depth_gain": (2.0, 3.0, 4.0),
    "k1": (0.6, 0.7, 0.8, 1.0),
    "k2": (3.0, 4.0),
    "k3": (3.0, 4.0, 6.0),
    "k4": (4.0, 5.0, 6.0, 8.0),
    "lead_x": (0.67, 0.8, 1.0, 1.25),   # lead_s as a multiple of the base's (rounded to 10 ms)
}

HELP = "search gains on the in-process SITL"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), required=True)
    p.add_argument("--config", metavar="FILE", help="TOML config applied over the autopilot's preset")
    p.add_argument("--budget", type=int, default=12, help="candidates to fly (after the gain check), default 12")
    p.add_argument("--max-tilt", type=float, default=30.0, metavar="DEG", help="reject peak tilts above this (deg)")
    p.add_argument("--duration", type=float, default=30.0, metavar="S", help="servo time per flight (s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the SITL and of the candidate order")
    p.add_argument("--json", metavar="PATH", help="write every candidate's result as JSON ('-': stdout, "
                                                  "the table and the fragment then go to stderr)")


def candidates(base: Config, rng: random.Random) -> list[dict]:
    """Candidates from the grid (the base's own first), each {"gains": a [gains] table,
    "control": {"lead_s": s}}. lead_s only matters for the lead mapping: with the integrate
    mapping the base's value is kept and that dimension is not searched."""
    g = base.gains
    lead = base.control.rate_mapping == "lead"
    own = {"gains": {"feature": g.feature, "depth_gain": g.depth_gain, "k1": g.k1, "k2": g.k2, "k3": g.k3, "k4": g.k4},
           "control": {"lead_s": base.control.lead_s}}
    out, seen = [own], {_key(own)}
    grid = []
    for feat, a, k1, k2, k3, k4, lead_x in itertools.product(*GRID.values()):
        if feat == "centroid" and a != GRID["depth_gain"][0]:
            continue
        if not lead and lead_x != 1.0:
            continue
        lead_s = max(0.01, round(base.control.lead_s * lead_x, 2))
        c = {"gains": {"feature": feat, "depth_gain": a if feat == "conditioned" else 1.0,
                       "k1": k1, "k2": k2, "k3": k3, "k4": k4},
             "control": {"lead_s": lead_s}}
        if _key(c) not in seen:
            seen.add(_key(c))
            grid.append(c)
    rng.shuffle(grid)
    return out + grid


def checked(cfg: Config):
    """check_gains(cfg), with the disturbance estimate's rate fitted to the candidate: its bound
    moves with the gains, so a candidate whose gains pass flies with a rate below both bounds by
    SCHEDULE_ADAPT_FRACTION (never above the configured one) instead of being rejected for it.
    Returns (cfg, report, the [estimator] keys changed)."""
    from offboard.control.gains import check_gains

    rep = check_gains(cfg)
    if rep.adaptation_ok:
        return cfg, rep, {}
    bound = min(rep.disturbance_rate_lyapunov, rep.disturbance_rate_timescale)
    if not bound > 0.0:  # no rate keeps L_a' < 0 with these gains: they fly without the estimate
        est = {"disturbance": False}
    else:
        est = {"disturbance_rate": float(f"{min(cfg.estimator.disturbance_rate, SCHEDULE_ADAPT_FRACTION * bound):.3g}")}
    cfg = cfg.replace(estimator=est)
    return cfg, check_gains(cfg), est


def _key(c: dict) -> tuple:
    return tuple(c["gains"].values()) + tuple(c["control"].values())


def fly_one(cfg: Config, autopilot: str, start, duration: float, seed: int) -> dict:
    from sitl.harness.missions import fly_mission

    boot = BOOT_POSITION_DELAY_S if autopilot == "ardupilot" else None
    # a candidate is scored on its servo; watching the hand-back after it would only cost time
    return fly_mission(cfg, autopilot, start, duration_s=duration, seed=seed, watch_s=0.0,
                       boot_position_delay_s=boot).summary


def run(args: argparse.Namespace) -> int:
    if args.budget < 1:
        raise ConfigError("--budget must be at least 1")
    base = load_config(args.config, autopilot=args.autopilot)
    rng = random.Random(args.seed)
    results = []
    flown = 0
    rejected = 0
    say = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    say(f"tuning for {args.autopilot}: up to {args.budget} candidates that pass the gain checker, "
        f"{len(STARTS)} starts each, peak tilt <= {args.max_tilt:g} deg")
    for cand in candidates(base, rng):
        if flown >= args.budget:
            break
        try:
            cfg = base.replace(gains=cand["gains"], control=cand["control"])
        except ConfigError:
            continue
        cfg, rep, cand["estimator"] = checked(cfg)
        if not rep.ok:
            rejected += 1
            continue
        flown += 1
        flights = [fly_one(cfg, args.autopilot, s, args.duration, args.seed) for s in STARTS]
        ok = all(f["outcome"] == "converged" and (f["peak_tilt_deg"] or 0.0) <= args.max_tilt for f in flights)
        settle = max((f["settle_time_s"] if f["settle_time_s"] is not None else math.inf) for f in flights)
        tilt = max((f["peak_tilt_deg"] or 0.0) for f in flights)
        res = {"gains": cand["gains"], "control": cand["control"], "estimator": cand.get("estimator", {}), "ok": ok, "worst_settle_s": settle if math.isfinite(settle) else None,
               "peak_tilt_deg": tilt, "outcomes": [f["outcome"] for f in flights],
               "fastest_mode_1_s": rep.fastest_mode_1_s, "slowest_mode_1_s": rep.slowest_mode_1_s}
        results.append(res)
        say(f"  [{flown:2d}/{args.budget}] {_label(cand):58s} "
            f"{'ok ' if ok else 'no '} worst settle {_fmt(res['worst_settle_s'])} s, peak tilt {tilt:5.1f} deg")
    good = sorted((r for r in results if r["ok"]), key=lambda r: r["worst_settle_s"])
    out = cs.human_stream(args)
    print(f"# offboard tune --autopilot {args.autopilot}: {flown} flown, {rejected} rejected by the gain checker "
          f"before flying, {len(good)} within limits", file=out)
    cs.write_json(args.json, {"autopilot": args.autopilot, "results": results})
    if not good:
        print("# no candidate converged within the limits; keep the current gains", file=out)
        return 1
    best = good[0]
    print(f"# best: worst-case settle {best['worst_settle_s']:.2f} s over {len(STARTS)} starts, "
          f"peak tilt {best['peak_tilt_deg']:.1f} deg; passes offboard check-gains", file=out)
    for section in ("gains", "control", "estimator"):   # [estimator] only when a rate was fitted
        if best[section]:
            print(f"[{section}]", file=out)
            for k, v in best[section].items():
                print(f"{k} = {toml_value(v)}", file=out)
    return 0


def _label(cand: dict) -> str:
    c = cand["gains"]
    f = "cond" if c["feature"] == "conditioned" else "centroid"
    a = f" a={c['depth_gain']:g}" if c["feature"] == "conditioned" else ""
    return f"{f}{a} k=({c['k1']:g}, {c['k2']:g}, {c['k3']:g}, {c['k4']:g}) lead {cand['control']['lead_s']:g} s"


def _fmt(x) -> str:
    return "  -  " if x is None else f"{x:5.2f}"
