"""Plain centroid (the paper) vs the depth-conditioned feature, side by side, on the
calibrated SITL flavours: settle time, peak tilt and final height error per start, and the
gain checker's verdict and lam_max/lam_min for each choice. Two more rows show the preset
with a hard tilt cut (limits.tilt_time_s = 0) instead of the soft approach to the limit, and
with a 5 Hz low-pass on the measured rates (control.rate_filter_hz); one gains that fail the
margin rule (lead_s 0.05 s, and on PX4 k 1, 3, 4, 4). "PM" is the checker's phase
margin of the lateral loop through the autopilot's measured rate loop (DERIVATION.md sec. 8).

Run: python tools/bench_features.py [--starts N] (13: every start of the grid, the edge start
(-0.04, 1.25, -0.5) included). Lockstep, deterministic (seed 0); ArduPilot's 40 s boot is
shortened to 2 s (the servo is the subject, not the boot).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from offboard.config import load_config  # noqa: E402
from offboard.control.gains import check_gains  # noqa: E402
from sitl.harness.missions import GRID_STARTS, STANDARD_START, fly_mission  # noqa: E402


def variants(ap: str):
    pre = load_config(autopilot=ap)
    yield "conditioned (preset)", pre
    failing = {"px4": {"gains": {"k1": 1.0, "k2": 3.0, "k3": 4.0, "k4": 4.0}, "control": {"lead_s": 0.05}},
               "ardupilot": {"control": {"lead_s": 0.05}}}[ap]
    yield "failing the margin rule (lead 0.05 s)", pre.replace(**failing)
    yield "conditioned, hard tilt cut", pre.replace(limits={"tilt_time_s": 0.0})
    yield "conditioned, 5 Hz rate filter", pre.replace(control={"rate_filter_hz": 5.0})
    yield "centroid, preset gains", pre.replace(gains={"feature": "centroid"})
    yield "centroid, paper gains (1,2.5,16,20)", pre.replace(gains={"feature": "centroid", "k1": 1.0, "k2": 2.5, "k3": 16.0, "k4": 20.0})


def main() -> None:
    ap_ = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap_.add_argument("--starts", type=int, default=6, help="starts per variant (standard + grid)")
    args = ap_.parse_args()
    starts = [STANDARD_START] + GRID_STARTS[: max(0, args.starts - 1)]
    print(f"{'autopilot':9s} {'feature / gains':36s} {'check':5s} {'lmax/lmin':>9s} {'converged':>9s} "
          f"{'settle med':>10s} {'settle max':>10s} {'tilt max':>8s} {'|dz| max':>8s} {'PM deg':>6s}")
    for ap in ("px4", "ardupilot"):
        for name, cfg in variants(ap):
            rep = check_gains(cfg)
            pm = "-" if rep.phase.crossover_hz is None else f"{rep.phase.phase_margin_deg:.1f}"
            boot = {"boot_position_delay_s": 2.0} if ap == "ardupilot" else {}
            res = [fly_mission(cfg, ap, s, **boot) for s in starts]
            conv = [r for r in res if r.summary["outcome"] == "converged"]
            settles = [r.summary["settle_time_s"] for r in conv]
            tilt = max((r.summary["peak_tilt_deg"] or 0.0) for r in res)
            dz = max(abs(r.height_error_m) for r in res if r.height_error_m is not None)
            med = f"{statistics.median(settles):10.2f}" if settles else f"{'-':>10s}"
            mx = f"{max(settles):10.2f}" if len(settles) == len(res) else f"{'-':>10s}"
            print(f"{ap:9s} {name:36s} {'ok' if rep.ok else 'FAIL':5s} {rep.lam_max / rep.lam_min:9.1f} "
                  f"{len(conv):>4d}/{len(res):<4d} {med} {mx} {tilt:8.1f} {dz:8.3f} {pm:>6s}",
                  flush=True)


if __name__ == "__main__":
    main()
