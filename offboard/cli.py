"""offboard: image-based visual servoing of a multirotor over MAVLink (PX4, ArduPilot), its gain
checker and its flight-log tools.

Each command is a module with `add_arguments(parser)`, `run(args) -> int` and `HELP`. The
product's own are listed here; more are discovered from the entry-point group
`offboard.commands` (name = "module" or "module:ATTR"), which is how the simulator harness adds `sim`,
`tune` and `sitl` without this package naming it. A command whose module cannot be imported
stays listed and says why.

Exit status (every command):
  0    success; a log cut inside its last record (a killed run) counts, with a warning
  1    negative verdict: not converged or not safe, a check-gains check fails, replay
       mismatches or commands outside the envelope
  2    bad arguments, config or input file: missing, empty, a folder holding no log, not a
       log, corrupt (plot still draws what precedes the damage); a port in use; gains the
       checker rejects (fly and sim refuse to fly them)
  3    link or vehicle problem: no heartbeat, a refused command, the link lost
  130  interrupted (Ctrl-C, SIGTERM, SIGHUP), after handing the vehicle back
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import textwrap
from importlib import metadata

from offboard.errors import ConfigError, GeometryError, LinkError, LogError, OffboardError

from offboard.commands.common import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_LINK, EXIT_OK, EXIT_VERDICT

ENTRY_POINT_GROUP = "offboard.commands"

# name -> (module, one-line help used when the module has no HELP)
COMMANDS: dict[str, tuple[str, str]] = {
    "check-gains": ("offboard.commands.check_gains", "check gains against Theorem 1 and the inner loop"),
    "fly": ("offboard.commands.fly", "fly against a real or external SITL autopilot over MAVLink"),
    "land": ("offboard.commands.land", "land on the target: fly --land"),
    "replay": ("offboard.commands.replay", "feed a recorded flight log through the controller"),
    "plot": ("offboard.commands.plot", "plot a flight log to PNG"),
    "calibrate": ("offboard.commands.calibrate", "calibrate the camera from images of a known pattern"),
    "detect": ("offboard.commands.detect", "detect the target in images or a video"),
    "teach": ("offboard.commands.teach", "record the desired view of the target"),
}


def _discovered() -> dict[str, str]:
    """Entry-point commands: name -> 'module' or 'module:ATTR'."""
    try:
        eps = metadata.entry_points(group=ENTRY_POINT_GROUP)
    except Exception:  # noqa: BLE001 - broken metadata must not take the product's commands down
        return {}
    return {ep.name: ep.value for ep in eps}


def _load(target: str):
    """'module' or 'module:ATTR' -> the object with add_arguments/run (ImportError if absent)."""
    module, _, attr = target.partition(":")
    mod = importlib.import_module(module)
    if not attr:
        return mod
    try:
        return getattr(mod, attr)
    except AttributeError:
        raise ImportError(f"{module} has no {attr}") from None


def _description() -> str:
    return textwrap.fill(__doc__.split("\n\n")[0].replace("\n", " "), 88)


def _epilog() -> str:
    return "exit status:\n" + __doc__.split("Exit status (every command):\n", 1)[1].rstrip()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="offboard", description=_description(), epilog=_epilog(),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    found = _discovered()
    # (name, target, fallback help): the product's commands (an entry point may replace one), then the rest
    table = [(name, found.pop(name, module), help_text) for name, (module, help_text) in COMMANDS.items()]
    table += [(name, target, "") for name, target in found.items()]
    for name, target, help_text in table:
        try:
            cmd = _load(target)
        except ImportError as exc:
            p = sub.add_parser(name, help=f"{help_text or name} (not available)", description=help_text)
            p.set_defaults(_unavailable=f"{name}: not available ({exc})")
            continue
        text = getattr(cmd, "HELP", None) or help_text or (cmd.__doc__ or name).strip().splitlines()[0]
        p = sub.add_parser(name, help=text, description=text, epilog=_epilog(),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        cmd.add_arguments(p)
        p.set_defaults(_run=cmd.run)
    return parser


def _version() -> str:
    from offboard import __version__

    return f"offboard {__version__}"


# a value that starts like a negative number or vector: -1, -0.8,1.7,-1.1, -.5, -1e3
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)[\d.,eE+\-]*$")


def join_negative_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """Rewrite `--start -0.8,1.7,-1.1` as `--start=-0.8,1.7,-1.1` for every option of the
    chosen command that takes a value: argparse would take the vector for an option."""
    sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    if sub is None:
        return list(argv)
    idx = next((i for i, tok in enumerate(argv) if tok in sub.choices), None)
    if idx is None:
        return list(argv)
    cmd_parser = sub.choices[argv[idx]]
    takes_value = {s for a in cmd_parser._actions if a.option_strings and a.nargs != 0 for s in a.option_strings}
    out = list(argv[: idx + 1])
    rest = argv[idx + 1:]
    i = 0
    while i < len(rest):
        tok = rest[i]
        if tok == "--":
            out.extend(rest[i:])
            break
        opt = tok if tok in takes_value else _unique_prefix(tok, takes_value)
        if opt and i + 1 < len(rest) and _NEGATIVE_VALUE.match(rest[i + 1]):
            out.append(f"{tok}={rest[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _unique_prefix(tok: str, options: set[str]) -> str | None:
    if not tok.startswith("--") or "=" in tok:
        return None
    hits = [o for o in options if o.startswith(tok)]
    return hits[0] if len(hits) == 1 else None


def exit_status_of(exc: BaseException) -> int:
    """The exit status an error ends a command with (see the table above)."""
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(exc, LinkError):
        return EXIT_LINK
    if isinstance(exc, (ConfigError, GeometryError, LogError)):
        return EXIT_INPUT
    if isinstance(exc, OSError):
        return EXIT_INPUT if getattr(exc, "filename", None) else EXIT_LINK
    return EXIT_VERDICT


def console_main() -> int:
    """The `offboard` executable: main() with the stop signals kept noted until the process
    exits, so a second SIGTERM/SIGHUP that lands after the hand-back, while results are written
    or the interpreter shuts down, cannot kill it half way (main() called in-process, by tests
    or scripts, gives the previous handlers back)."""
    rc = main(keep_signals=True)
    # all done (handed back, logged): a stop signal landing during interpreter shutdown, when
    # Python has put the default handlers back, would otherwise kill the process and lose rc
    import signal

    from offboard.runtime import signals

    signals.install(("SIGTERM", "SIGHUP"), signal.SIG_IGN)
    return rc


def main(argv: list[str] | None = None, *, keep_signals: bool = False) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(join_negative_values(parser, argv))
    except SystemExit as exc:  # usage errors (2) and --help/--version (0), as a return value
        return exc.code if isinstance(exc.code, int) else EXIT_INPUT
    if args.command is None:
        parser.print_help()
        return EXIT_INPUT
    if getattr(args, "_unavailable", None):
        print(args._unavailable, file=sys.stderr)
        return EXIT_INPUT
    name = f"offboard {args.command}"
    from offboard.commands.common import STOP, check_log_args

    STOP.received.clear()
    STOP.install()  # SIGTERM/SIGHUP outside a flight: noted, never a half-written log
    try:
        check_log_args(args)  # --plot with --no-log, plot file names: the same rule everywhere
        rc = int(args._run(args) or 0)
        if STOP.requested and rc == EXIT_OK:
            print(f"{name}: {STOP.requested} received: stopped", file=sys.stderr)
            return EXIT_INTERRUPTED
        return rc
    except ConfigError as exc:
        print(f"{name}: {getattr(exc, 'label', 'config error')}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except (OffboardError, OSError) as exc:  # a LogError among them: exit 2, like a bad config
        print(f"{name}: {exc}", file=sys.stderr)
        return exit_status_of(exc)
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if not keep_signals:
            STOP.restore()


if __name__ == "__main__":
    sys.exit(console_main())
