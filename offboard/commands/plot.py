"""`offboard plot LOG [-o out.png]`: draw a flight log against vehicle time (PNG, headless).

Exit status (offboard/cli.py): 0 written (also for a log cut inside its last record, with a
warning); 2 for a missing, empty, unknown or corrupt log (a corrupt one is still drawn up to
the damage, so the picture shows what happened before it) or an output that cannot be written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from offboard.commands import common as cs
from offboard.errors import ConfigError

HELP = "plot a flight log to PNG"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="log folder, flight.jsonl, .tlog, .ulg or .bin (.xz accepted)")
    p.add_argument("-o", "--output", metavar="PNG",
                   help="output image (.png, .svg, .pdf, .jpg; no extension: .png is added). Default: "
                        "plot.png inside a log folder, else the log's name with .png, beside it")
    p.add_argument("--config", metavar="F", help="controller config for logs that must be replayed first")
    p.add_argument("--target-ned", type=cs.vec3_arg("--target-ned"), metavar="N,E,D",
                   help="target centre (m, NED): replay with a virtual camera and plot that")


def default_output(log: Path) -> Path:
    """Where `plot LOG` writes without -o (as --help says)."""
    if log.is_dir():
        return log / "plot.png"
    name = log.name[:-3] if log.name.endswith(".xz") else log.name
    stem = name[: -len(Path(name).suffix)] if Path(name).suffix else name
    return log.with_name(stem + ".png")


def run(args: argparse.Namespace) -> int:
    from offboard.logs.plot import plot_log

    log = Path(args.log)
    out = cs.plot_output_path(args.output, "-o") if args.output else default_output(log)
    if args.output and out != Path(args.output):
        print(f"offboard plot: -o {args.output} has no extension: writing {out}", file=sys.stderr)
    try:
        path, error = plot_log(log, out, args.config, args.target_ned, with_error=True)
    except OSError as exc:
        raise ConfigError(f"cannot write {out}: {exc.strerror or exc}; choose another place with -o") from None
    print(f"wrote {path}", file=sys.stderr)
    if error is not None:
        print(f"offboard plot: warning: {error}", file=sys.stderr)
        if error.get("kind") != "truncated":
            return cs.EXIT_INPUT
    return cs.EXIT_OK
