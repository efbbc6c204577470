"""The presets' settle table: each flavour's preset flown from the standard start and every
start of the grid, with the hover parameter 10 % low, exact and 10 % high; one markdown row per
start, each cell the settle time (s) and peak tilt (deg), and the outcome where it did not
converge. tests/closed_loop/test_flavours.py asserts what every cell must satisfy (on rendered
images, for a fixed subset of the starts: the whole table is too slow for the suite).

Run: python tools/settle_table.py [--autopilot px4|ardupilot] [--camera points|images]
[--estimate-errors recorded|position|none] [--config F]. Lockstep, deterministic (seed 0); the flavour's
default estimate errors (recorded); PX4 from boot, ArduPilot's 40 s boot shortened to 2 s (the
servo is the subject, not the boot). images: rendered frames -> detect -> bearings, as
`offboard sim --camera images --pixel-noise 1`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from offboard.config import load_config  # noqa: E402
from sitl.estimate_error import MODES  # noqa: E402
from sitl.harness.missions import GRID_STARTS, STANDARD_START, fly_mission  # noqa: E402

FLAVOURS = ("px4", "ardupilot")
HOVER_ERRORS = (-0.10, 0.0, 0.10)
BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}


def cell(summary: dict) -> str:
    """'settle s, tilt deg', with the outcome where it did not converge."""
    settle = "-" if summary["settle_time_s"] is None else f"{summary['settle_time_s']:.1f}"
    text = f"{settle}, {summary['peak_tilt_deg'] or 0.0:.1f}"
    return text if summary["outcome"] == "converged" else f"{text} ({summary['outcome']})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--autopilot", choices=FLAVOURS, action="append",
                    help="a flavour (repeatable; default: both)")
    ap.add_argument("--camera", choices=("points", "images"), default="points")
    ap.add_argument("--estimate-errors", choices=MODES, default=None,
                    help="the flavours' estimate errors (default: theirs, recorded)")
    ap.add_argument("--config", default=None, help="a TOML config applied over the flavour's preset")
    args = ap.parse_args(argv)
    kw = {"camera": args.camera}
    if args.estimate_errors is not None:
        kw["estimate_errors"] = args.estimate_errors
    print("| flavour | start N, E, D (m) | "
          + " | ".join(f"hover {h:+.0%}: settle s, tilt deg" for h in HOVER_ERRORS) + " |")
    print("|---|---|" + "---|" * len(HOVER_ERRORS))
    for autopilot in args.autopilot or FLAVOURS:
        cfg = load_config(args.config, autopilot=autopilot)
        for start in [STANDARD_START] + GRID_STARTS:
            cells = [cell(fly_mission(cfg, autopilot, start, hover_error=h, watch_s=0.0, **BOOT[autopilot], **kw).summary)
                     for h in HOVER_ERRORS]
            print(f"| {autopilot} | {start[0]:+.2f}, {start[1]:+.2f}, {start[2]:+.2f} | " + " | ".join(cells) + " |",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
