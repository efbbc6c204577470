"""`offboard check-gains [--config FILE]`: Theorem 1, the quadratic form and time scales.

Without --autopilot it checks what `offboard sim` flies by default: the PX4 preset under
--config (`--autopilot none`: the bare built-in defaults). Exit status 0 when every check
holds, 1 otherwise, 2 for a bad config (the table in offboard/cli.py).
"""

from __future__ import annotations

import argparse


HELP = "check gains against Theorem 1 and the inner loop"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="TOML config (default: the built-in defaults)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot", "none"), default="px4",
                   help="start from that autopilot's preset (offboard/presets/) before --config "
                        "(default px4: the gains `offboard sim` flies by default; none: no preset)")
    p.add_argument("--json", metavar="PATH", help="also write the report as JSON ('-': stdout, the text to stderr)")


def run(args: argparse.Namespace) -> int:
    from offboard.config import load_config
    from offboard.control.gains import check_gains

    from offboard.commands.common import human_stream, write_json

    autopilot = None if args.autopilot == "none" else args.autopilot
    cfg = load_config(args.config, autopilot=autopilot)
    report = check_gains(cfg)
    g = cfg.gains
    out = human_stream(args)
    print(f"preset: {autopilot or 'none (built-in defaults)'}; config: {args.config or '-'}", file=out)
    print(f"gains k1..k4 = {g.k1:g}, {g.k2:g}, {g.k3:g}, {g.k4:g}; mass {cfg.vehicle.mass_kg:g} kg; "
          f"depth bounds [{g.depth_min_m:g}, {g.depth_max_m:g}] m; desired {cfg.desired.position_m} m NED", file=out)
    print(report.text(), file=out)
    if args.json:
        write_json(args.json, {
                "autopilot": autopilot, "ok": report.ok, "lam_min": report.lam_min, "lam_max": report.lam_max,
                "theorem1": [{"name": i.name, "lhs": i.lhs, "rhs": i.rhs, "holds": i.holds}
                             for i in report.inequalities],
                "qform_min_eig": report.qform_min_eig, "slowest_mode_1_s": report.slowest_mode_1_s,
                "fastest_mode_1_s": report.fastest_mode_1_s, "failures": report.failures(),
            })
    return 0 if report.ok else 1
