"""`offboard plot LOG [-o out.png]`: draw a flight log against time (PNG, headless)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from offboard.errors import LogError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="log folder, flight.jsonl, .tlog, .ulg or .bin (.xz accepted)")
    p.add_argument("-o", "--output", metavar="PNG", help="output image (default: LOG's name + .png beside it)")
    p.add_argument("--config", metavar="F", help="controller config for logs that must be replayed first")
    p.add_argument("--target-ned", metavar="N,E,D",
                   help="target centre (m, NED): replay with a virtual camera and plot that")


def run(args: argparse.Namespace) -> int:
    from offboard.commands.args import parse_vec3
    from offboard.logs.plot import plot_log

    target = parse_vec3(args.target_ned, "--target-ned") if args.target_ned else None
    log = Path(args.log)
    out = Path(args.output) if args.output else (log / "plot.png" if log.is_dir() else log.with_suffix(".png"))
    try:
        path = plot_log(log, out, args.config, target)
    except LogError as exc:
        print(f"offboard plot: {exc}", file=sys.stderr)
        return 1 if log.exists() else 2
    print(f"wrote {path}", file=sys.stderr)
    return 0
