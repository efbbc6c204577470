"""The `offboard` command. Each subcommand lives in its own module with two functions:
`add_arguments(parser)` and `run(args) -> int` (exit status). Modules are imported lazily so
`offboard --help` stays fast and one broken optional dependency does not take all commands down.

Exit status convention: 0 success, 1 the run's verdict was negative, 2 bad arguments/config.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from offboard.errors import ConfigError, OffboardError

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "check-gains": ("offboard.commands.check_gains", "check gains against Theorem 1 and the inner loop"),
    "sim": ("offboard.commands.sim", "fly the default mission on the built-in simulated vehicle"),
    "fly": ("offboard.commands.fly", "fly against a real or external SITL autopilot over MAVLink"),
    "sitl": ("sitl.command", "run the simulated vehicle standalone over MAVLink on loopback"),
    "tune": ("offboard.commands.tune", "search gains on the in-process SITL"),
    "replay": ("offboard.commands.replay", "feed a recorded flight log through the controller"),
    "plot": ("offboard.commands.plot", "plot a flight log to PNG"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="offboard", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:  # a command whose module is missing stays listed, says why
            p.set_defaults(_unavailable=f"{name}: not available ({exc})")
            continue
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _version() -> str:
    from offboard import __version__

    return f"offboard {__version__}"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if getattr(args, "_unavailable", None):
        print(args._unavailable, file=sys.stderr)
        return 2
    try:
        return int(args._run(args) or 0)
    except ConfigError as exc:
        print(f"offboard {args.command}: config error: {exc}", file=sys.stderr)
        return 2
    except OffboardError as exc:
        print(f"offboard {args.command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"offboard {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
