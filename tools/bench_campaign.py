"""Campaign speed: CPU seconds per flight (per controller, this process) and the wall time of N
scenarios on K workers, with the projection to a 200-scenario campaign.

    python tools/bench_campaign.py [--cpu-runs 6] [--runs 20] [--workers 2] [--seed 0] [--profile OUT]
CPU time (time.process_time) is what to compare on a shared machine; the wall time is only
meaningful when the machine is quiet. --runs 0 skips the wall-time run; --profile writes a
cProfile of the first scenario's flights (read it with python -m pstats OUT).
"""

from __future__ import annotations

import argparse
import time

from sitl.harness.campaign import CampaignSettings, fly_index, run_local
from sitl.harness.campaign_scenario import CONTROLLERS


def cpu_per_flight(st: CampaignSettings, runs: int) -> dict[str, float]:
    """Mean CPU seconds of one flight per controller over scenarios 0..runs-1."""
    out = {}
    for c in st.controllers:
        one = CampaignSettings(st.runs, st.seed, st.autopilots, (c,), st.servo_s, st.config)
        c0 = time.process_time()
        for i in range(runs):
            fly_index(one, i)
        out[c] = (time.process_time() - c0) / runs
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cpu-runs", type=int, default=6)
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--autopilot", choices=("px4", "ardupilot", "both"), default="px4")
    ap.add_argument("--profile", metavar="OUT")
    a = ap.parse_args()
    aps = ("px4", "ardupilot") if a.autopilot == "both" else (a.autopilot,)
    st = CampaignSettings(runs=max(a.runs, 1), seed=a.seed, autopilots=aps, controllers=CONTROLLERS)
    if a.profile:
        import cProfile

        cProfile.runctx("fly_index(st, 0)", globals(), {"st": st, "fly_index": fly_index}, a.profile)
    if a.cpu_runs > 0:
        cpu = cpu_per_flight(st, a.cpu_runs)
        mean = sum(cpu.values()) / len(cpu)
        print("CPU s per flight (scenarios 0..%d): " % (a.cpu_runs - 1)
              + ", ".join(f"{c} {v:.2f}" for c, v in cpu.items()) + f"; mean {mean:.2f}")
        print(f"projected 200 scenarios x {len(CONTROLLERS)} on {a.workers} idle cores: "
              f"{200 * len(CONTROLLERS) * mean / a.workers:.0f} s")
    if a.runs > 0:
        t0 = time.perf_counter()
        rows = run_local(st, a.workers, progress=None)
        wall = time.perf_counter() - t0
        print(f"{a.runs} scenarios x {len(CONTROLLERS)} controllers = {len(rows)} flights on {a.workers} workers: "
              f"{wall:.1f} s wall -> 200 scenarios ~ {wall / a.runs * 200:.0f} s")


if __name__ == "__main__":
    main()
