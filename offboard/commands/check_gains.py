"""`offboard check-gains [--config FILE]`: Theorem 1, the quadratic form and time scales.

Exit status 0 when every check holds, 1 otherwise, 2 for a bad config.
"""

from __future__ import annotations

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML config (default: the built-in defaults)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"),
                   help="start from that autopilot's preset (offboard/presets/) before --config")
    p.add_argument("--json", metavar="PATH", help="also write the report as JSON")


def run(args: argparse.Namespace) -> int:
    from offboard.config import load_config
    from offboard.control.gains import check_gains

    cfg = load_config(args.config, autopilot=args.autopilot)
    report = check_gains(cfg)
    g = cfg.gains
    print(f"gains k1..k4 = {g.k1:g}, {g.k2:g}, {g.k3:g}, {g.k4:g}; mass {cfg.vehicle.mass_kg:g} kg; "
          f"depth bounds [{g.depth_min_m:g}, {g.depth_max_m:g}] m; desired {cfg.desired.position_m} m NED")
    print(report.text())
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({
                "ok": report.ok, "lam_min": report.lam_min, "lam_max": report.lam_max,
                "theorem1": [{"name": i.name, "lhs": i.lhs, "rhs": i.rhs, "holds": i.holds}
                             for i in report.inequalities],
                "qform_min_eig": report.qform_min_eig, "slowest_mode_1_s": report.slowest_mode_1_s,
                "fastest_mode_1_s": report.fastest_mode_1_s, "failures": report.failures(),
            }, fh, indent=2)
    return 0 if report.ok else 1
