"""The real PX4's closed-loop limit cycle beside the PX4 flavour's, on the OLD PX4 preset.

    python tools/calibrate_limit_cycle.py [--log ../shared/logs/closed-loop/px4-1.18-sih-truthcam.flight.jsonl.xz]
                                          [--seed N] [--old-flavour]

Reads the real flight's log (the project's flight.jsonl, optionally .xz): measured body rates
('o' records, vehicle time) and the estimate's distance from the goal (1.5, -1.0, -2.0), from
the first controller reset (engagement). Flies the same preset (the log's resolved config, pinned
in tests/sitl/test_frequency_limit_cycle.py, whose `fly` this reuses) on the SITL in lockstep
with truth bearings for 45 s, never ending the servo early. Prints per 5 s window: dominant
frequency and band amplitude (sitl.calibration_sweep.oscillation) of roll and pitch rate, and
the error range. --old-flavour flies the pre-calibration PX4 constants instead.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import lzma
import math
import os
import sys

from sitl import calibration_sweep as cs

HERE = os.path.dirname(os.path.abspath(__file__))
TEST = os.path.join(HERE, "..", "tests", "sitl", "test_frequency_limit_cycle.py")


def _test_module():
    spec = importlib.util.spec_from_file_location("limit_cycle_flight", TEST)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def read_log(path: str, goal=(1.5, -1.0, -2.0)) -> dict:
    """Roll/pitch rate and estimate error after engagement from a flight.jsonl(.xz)."""
    opener = lzma.open if path.endswith(".xz") else open
    rec = {"t": [], "p": [], "q": [], "e": []}
    t0 = None
    with opener(path, "rt") as f:
        for line in f:
            d = json.loads(line)
            if d[0] == "r" and t0 is None:
                t0 = d[1]
            elif d[0] == "o" and t0 is not None and d[1] >= t0:
                rec["t"].append(d[1] - t0)
                rec["p"].append(d[3][0])
                rec["q"].append(d[3][1])
                rec["e"].append(math.dist(d[6], goal) if d[6] else math.nan)
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", default="", help="the real flight's flight.jsonl(.xz)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--old-flavour", action="store_true")
    args = ap.parse_args(argv)
    mod = _test_module()
    runs = []
    if args.log:
        runs.append(("real PX4 (estimate error)", read_log(args.log)))
    over = {}
    if args.old_flavour:
        from sitl.vehicle import AxisLoop
        over = dict(setpoint_delay_s=0.02,
                    roll=AxisLoop(kp_1_s=27.15, ki_1_s2=3.615, tau_motor_s=0.0494, acc_max_rad_s2=25.15, k_att_1_s=6.5),
                    pitch=AxisLoop(kp_1_s=18.48, ki_1_s2=6.953, tau_motor_s=0.0355, acc_max_rad_s2=16.47, k_att_1_s=6.5))
    sim = mod.fly(seed=args.seed, **over)
    runs.append((f"SITL px4{' (old flavour)' if over else ''} seed {args.seed} (truth error)", sim))
    for name, rec in runs:
        print(f"\n{name}\n  window s   roll Hz  amp rad/s   pitch Hz  amp rad/s   error m (min..max)")
        for a in range(0, 45, 5):
            idx = [i for i, t in enumerate(rec["t"]) if a <= t < a + 5]
            if len(idx) < 50:
                continue
            t = [rec["t"][i] for i in idx]
            fp, amp_p = cs.oscillation(t, [rec["p"][i] for i in idx])
            fq, amp_q = cs.oscillation(t, [rec["q"][i] for i in idx])
            e = [rec["e"][i] for i in idx if not math.isnan(rec["e"][i])]
            print(f"  {a:3d}-{a + 5:<3d}    {fp:6.2f}  {amp_p:9.3f}   {fq:8.2f}  {amp_q:9.3f}   "
                  f"{min(e):.3f}..{max(e):.3f}")
    s = sim["summary"]
    print(f"\nSITL summary: outcome {s['outcome']}, final error {s['final_error_m']}, settle {s['settle_time_s']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
