"""Frequency response of each SITL flavour's rate loops beside its recorded autopilot.

    python tools/calibrate_sweep.py [--autopilot px4|ardupilot] [--seed N] [--seeds K]
                                    [--recordings DIR] [--markdown]

Flies the recorded sine sweep (roll then pitch rate, 0.4 sin(2 pi f t), f = 0.5..6 Hz) against
the SITL over MAVLink bytes in lockstep like the recording client did (sitl.calibration_sweep.
fly_sweep), analyses the recording and our run with the same sine fit (analyse) and prints f,
recorded gain / phase, ours, the differences and the verdict (gain within 0.1, phase within
5 deg). --recordings reads the original files (e.g. ../shared/sysid) instead of the compact
copies in sitl/data/sysid. --seeds K also flies seeds N+1..N+K-1 and prints how many pass at
each frequency (gyro noise makes PX4's 6 Hz phase vary by ~+-2 deg from seed to seed).
Exit status 1 if any row of seed N fails.
"""

from __future__ import annotations

import argparse
import os
import sys

from sitl import calibration_sweep as cs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--autopilot", choices=("px4", "ardupilot"), action="append")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--recordings", default="", help="directory of the original *-sweep.json.gz files")
    ap.add_argument("--markdown", action="store_true", help="print one markdown table")
    args = ap.parse_args(argv)
    names = args.autopilot or ["px4", "ardupilot"]
    tables = {}
    bad = 0
    for name in names:
        path = os.path.join(args.recordings, cs.SWEEP_RECORDINGS[name]) if args.recordings else None
        recorded = cs.analyse(cs.load_sweep(name, path))
        rows = cs.compare(recorded, cs.analyse(cs.fly_sweep(name, seed=args.seed)))
        extra = [cs.compare(recorded, cs.analyse(cs.fly_sweep(name, seed=args.seed + k)))
                 for k in range(1, max(1, args.seeds))]
        tables[name] = rows
        bad += sum(not r["ok"] for r in rows)
        if args.markdown:
            continue
        print(f"\n{name}: recorded vs SITL (seed {args.seed}); gain within {cs.GAIN_TOL}, "
              f"phase within {cs.PHASE_TOL_DEG:g} deg" + (f"; other seeds passing" if extra else ""))
        print(f"  {'axis':5s} {'f Hz':>5s}  {'rec gain':>8s} {'phase':>7s}  {'our gain':>8s} {'phase':>7s}"
              f"  {'d gain':>6s} {'d phase':>7s}  ok")
        for i, r in enumerate(rows):
            more = f"  {sum(e[i]['ok'] for e in extra)}/{len(extra)}" if extra else ""
            print(f"  {('roll', 'pitch')[r['axis']]:5s} {r['f_hz']:5g}  {r['rec_gain']:8.2f} {r['rec_phase']:7.1f}"
                  f"  {r['gain']:8.2f} {r['phase']:7.1f}  {r['d_gain']:+6.2f} {r['d_phase']:+7.1f}"
                  f"  {'yes' if r['ok'] else 'NO'}{more}")
    if args.markdown:
        print(cs.table(tables))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
