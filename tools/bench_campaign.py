"""Campaign speed: wall time of N scenarios (each flown by every controller) on K workers,
and the CPU seconds per flight in this process.

    python tools/bench_campaign.py [--runs 20] [--workers 2] [--seed 0]
Prints one line per measurement and the projected wall time of a 200-scenario campaign.
"""

from __future__ import annotations

import argparse
import time

from sitl.harness.campaign import CampaignSettings, fly_index, run_local
from sitl.harness.campaign_scenario import CONTROLLERS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    st = CampaignSettings(runs=a.runs, seed=a.seed)
    c0 = time.process_time()
    fly_index(st, 0)
    cpu = (time.process_time() - c0) / len(CONTROLLERS)
    print(f"one flight: {cpu:.2f} CPU s (scenario 0, mean of {len(CONTROLLERS)} controllers)")
    t0 = time.perf_counter()
    rows = run_local(st, a.workers, progress=None)
    wall = time.perf_counter() - t0
    print(f"{a.runs} scenarios x {len(CONTROLLERS)} controllers = {len(rows)} flights on {a.workers} workers: "
          f"{wall:.1f} s wall -> 200 scenarios ~ {wall / a.runs * 200:.0f} s")


if __name__ == "__main__":
    main()
