"""Compare each SITL flavour with its recorded autopilot and draw simulated over recorded.

    python tools/calibrate.py [--seed N] [--seeds K] [--png sitl_calibration.png]

Replays the setpoint `events` of sitl/data/sysid/*.json.gz through the matching flavour over
lockstep MAVLink (sitl.calibration.simulate) and prints recorded vs simulated figures with
the acceptance rule of each (t50/t90 within 20 %, overshoot within 10 points, hover throttle
within 0.01, thrust gain within 15 %, noise std within a factor 1.5). Exit status 1 if any fails.
"""

from __future__ import annotations

import argparse
import sys

from sitl import calibration as cal


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=1, help="also report the spread over this many seeds")
    ap.add_argument("--png", default="sitl_calibration.png", help="output plot ('' to skip)")
    args = ap.parse_args(argv)
    bad = 0
    sims = {}
    for name in ("px4", "ardupilot"):
        rec = cal.load_recording(name)
        r = cal.figures(rec)
        runs = [cal.simulate(name, seed=args.seed + i, rec=rec) for i in range(max(1, args.seeds))]
        sims[name] = (rec, runs[0])
        rows = cal.compare(r, cal.figures(runs[0]))
        extra = [cal.compare(r, cal.figures(s)) for s in runs[1:]]
        print(f"\n{name}: recorded vs simulated (seed {args.seed})")
        print(f"  {'figure':18s} {'recorded':>10s} {'simulated':>10s}  rule            ok"
              + ("  (other seeds ok)" if extra else ""))
        for i, (k, a, b, ok) in enumerate(rows):
            kind, tol = cal.tolerance_for(k)
            rule = {"rel": f"within {tol:.0%}", "abs": f"within {tol:g}", "ratio": f"factor {tol:g}"}[kind]
            more = " " + "".join("y" if e[i][3] else "n" for e in extra) if extra else ""
            print(f"  {k:18s} {a:10.4f} {b:10.4f}  {rule:14s} {'yes' if ok else 'NO '}{more}")
            bad += not ok
        print(f"  hover parameter {runs[0]['hover_param']:.3f}, simulated trim {runs[0]['hover_trim']:.4f}, "
              f"recorded trim {rec['hover_trim']:.4f}")
    if args.png:
        plot(sims, args.png)
        print(f"\nplot: {args.png}")
    return 1 if bad else 0


def plot(sims: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 2, figsize=(12, 11))
    for col, name in enumerate(("px4", "ardupilot")):
        rec, sim = sims[name]
        for row, key in enumerate(("rollspeed", "pitchspeed", "yawspeed")):
            ax = axes[row][col]
            for data, label, style in ((rec, "recorded", "-"), (sim, "simulated", "-")):
                s = cal._series(data, "ATTITUDE")
                ax.plot([t for t, _ in s], [m[key] for _, m in s], style, lw=0.8, label=label)
            ax.step([e["t_s"] for e in rec["events"]], [e["rates"][row] for e in rec["events"]],
                    where="post", color="k", lw=0.8, label="setpoint")
            ax.set_title(f"{name}: {key} (rad/s)")
            ax.legend(fontsize=7)
        ax = axes[3][col]
        for data, label in ((rec, "recorded"), (sim, "simulated")):
            s = cal._series(data, "HIGHRES_IMU")
            ax.plot([t for t, _ in s], [-m["zacc"] for _, m in s], lw=0.6, label=f"{label} -zacc")
        ax.set_title(f"{name}: specific force z (m/s^2)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


if __name__ == "__main__":
    sys.exit(main())
