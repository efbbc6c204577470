"""Argument helpers every command uses (product commands here, and the harness's `sim`,
`tune`, `sitl`): vectors, ports and connection URLs, logging flags, `--json PATH|-`, the
live progress line and the run summary.

Errors are ConfigError (exit status 2, see offboard/cli.py) naming the option and the value,
so a user's mistake never ends in a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from offboard.commands.ports import (PortInUse, add_port_argument, check_connect_url, describe_port_holder,
                                     open_link_transport, port_number)
from offboard.errors import ConfigError, LogError

__all__ = ["EXIT_OK", "EXIT_VERDICT", "EXIT_INPUT", "EXIT_LINK", "EXIT_INTERRUPTED", "LINK_OUTCOMES",
           "flight_exit_status", "StopSignals", "STOP", "check_not_stopped", "parse_vec3", "vec3_arg", "port_number", "add_port_argument", "check_connect_url",
           "describe_port_holder", "open_link_transport", "PortInUse", "positive", "add_common_arguments",
           "check_log_args", "plot_output_path", "open_recorder", "close_recorder", "Progress", "print_summary", "write_json",
           "json_to_stdout", "human_stream"]


# ---- exit status (the table is in offboard/cli.py's docstring) -----------------------------
EXIT_OK, EXIT_VERDICT, EXIT_INPUT, EXIT_LINK, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
# mission outcomes that are the link's or the vehicle's problem, not the controller's verdict
LINK_OUTCOMES = frozenset({"aborted:no-heartbeat", "aborted:no-telemetry", "aborted:link-lost",
                           "aborted:offboard-not-ready", "aborted:takeoff-failed", "aborted:not-armed",
                           "aborted:not-ready", "aborted:param-not-applied", "aborted:offboard-rejected"})


def flight_exit_status(outcome: str | None, verdict_status: int) -> int:
    """A flight command's exit status: 3 for a link/vehicle outcome, 130 when a signal or
    Ctrl-C stopped it, else the verdict's own (0 or 1)."""
    o = outcome or ""
    if o in LINK_OUTCOMES:
        return EXIT_LINK
    reason = o.split(":", 1)[1] if o.startswith("aborted:") else ""
    if reason in ("interrupted", "signal") or reason.startswith("sig"):
        return EXIT_INTERRUPTED
    return verdict_status


# ---- signals outside the flight --------------------------------------------------------
class StopSignals:
    """SIGTERM / SIGHUP while a command runs but no flight runner has its own handlers (before
    the flight, or writing results after it): noted, not fatal, so a late second signal does
    not kill the process half way through the log and JSON. Commands that wait before flying
    poll `requested` and stop; a third signal raises KeyboardInterrupt (the user insists).
    During the flight the runner's handlers (offboard/runtime/runner.py) take over."""

    NAMES = ("SIGTERM", "SIGHUP")

    def __init__(self):
        self.received: list[str] = []
        self._old: dict = {}

    @property
    def requested(self) -> str | None:
        return self.received[0] if self.received else None

    def _on(self, signum, _frame) -> None:
        import signal

        self.received.append(signal.Signals(signum).name)
        if len(self.received) >= 3:
            raise KeyboardInterrupt

    def install(self) -> "StopSignals":
        from offboard.runtime import signals

        self._old.update(signals.install(self.NAMES, self._on))
        return self

    def restore(self) -> None:
        from offboard.runtime import signals

        signals.restore(self._old)
        self._old.clear()


STOP = StopSignals()


def check_not_stopped(what: str = "") -> None:
    """KeyboardInterrupt when SIGTERM/SIGHUP came before the flight (nothing to hand back)."""
    if STOP.requested:
        raise KeyboardInterrupt(f"{STOP.requested}{' ' + what if what else ''}")


# ---- values ------------------------------------------------------------------------------
def parse_vec3(text: str, what: str) -> tuple[float, float, float]:
    """'1,2,-3' -> (1.0, 2.0, -3.0) in metres (NED); ConfigError naming `what` otherwise."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ConfigError(f"{what} must be three finite numbers N,E,D in metres, got {text!r}")
    return v  # type: ignore[return-value]


def vec3_arg(what: str):
    """An argparse `type=` for an N,E,D option: bad input is argparse's usage error (exit 2).
    Negative first components (`--start -0.8,1.7,-1.1`) reach it thanks to cli.main."""
    def parse(text: str) -> tuple[float, float, float]:
        try:
            return parse_vec3(text, what)
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = "N,E,D vector"
    return parse


def positive(what: str, value: float | None, allow_none: bool = False) -> None:
    """ConfigError unless value is a finite number > 0 (None allowed when allow_none)."""
    if value is None and allow_none:
        return
    if value is None or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{what} must be a finite number > 0, got {value!r}")


# ---- logging flags -----------------------------------------------------------------------
def add_common_arguments(p: argparse.ArgumentParser) -> None:
    """--config, --duration, --json, --log/--no-log, --plot: the flight commands' common flags."""
    p.add_argument("--config", metavar="F", help="TOML config (default: the built-in defaults)")
    p.add_argument("--duration", type=float, default=40.0, metavar="S",
                   help="longest servo time before handing back (s, default 40)")
    p.add_argument("--json", metavar="PATH", help="write the run summary as one JSON object ('-': stdout, "
                                                  "the human summary then goes to stderr)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--log", metavar="DIR",
                   help="flight log folder (default: ./flight-logs/YYYY-MM-DD/HHMMSS-<command>)")
    g.add_argument("--no-log", action="store_true", help="do not record a flight log")
    p.add_argument("--plot", metavar="PNG", help="plot the flight log to this PNG afterwards (needs the log)")


def check_log_args(args) -> None:
    """Refuse flag combinations that would silently do nothing, before anything runs
    (cli.main calls this for every command that has the flags)."""
    if getattr(args, "plot", None) and getattr(args, "no_log", False):
        raise ConfigError("--plot draws the flight log, and --no-log records none: drop --no-log "
                          "(or give --log DIR to choose where it goes)")
    if getattr(args, "plot", None):
        args.plot = str(plot_output_path(args.plot, "--plot"))


PLOT_FORMATS = (".png", ".svg", ".pdf", ".jpg", ".jpeg")


def plot_output_path(path: str | Path, what: str = "-o") -> Path:
    """Where a plot really goes: a name without an extension gets .png (and the command says
    the name it wrote); an extension the plotter cannot write is refused."""
    p = Path(path)
    if p.name in ("", ".", "..") or str(path).endswith(("/", "\\")) or p.is_dir():
        raise ConfigError(f"{what} {str(path)!r} is a folder: give a file name such as plot.png")
    if not p.suffix:
        return p.with_name(p.name + ".png")
    if p.suffix.lower() not in PLOT_FORMATS:
        raise ConfigError(f"{what} {str(path)!r}: cannot write {p.suffix!r} images; use one of "
                          f"{', '.join(PLOT_FORMATS)} (or no extension for .png)")
    return p


def open_recorder(args, cfg, meta: dict, label: str | None = None):
    """FlightRecorder per --log/--no-log, or None. Default folder: a fresh dated one that no
    other run holds (two runs in the same second get -2, -3 ...)."""
    if args.no_log:
        return None
    try:
        from offboard.logs.recorder import FlightRecorder, new_log_dir
    except ImportError as exc:
        print(f"warning: flight recorder not available ({exc}); flying without a log", file=sys.stderr)
        return None
    if args.log:
        return FlightRecorder(args.log, cfg, meta)
    label = label or str(meta.get("command") or "flight")
    for _ in range(20):  # another process may take the same name between the check and the open
        try:
            return FlightRecorder(new_log_dir("flight-logs", label), cfg, meta)
        except LogError as exc:
            if "already exists" not in str(exc):
                raise
    raise LogError("could not find a free flight-log folder under flight-logs/: give --log DIR")


def close_recorder(rec, mission, summary: dict, args) -> None:
    """Write what is left of the log (transitions and failsafes if the runtime did not write
    them as they happened), close it, print its path and plot it if --plot asked."""
    out = human_stream(args)
    if rec is None:
        return
    if not hasattr(rec, "event"):  # a recorder without live events: write them now
        for t in mission.transitions:
            _try(rec.transition, t.t_s, t.src, t.dst, t.reason)
        for f in mission.failsafes:
            _try(rec.failsafe, f.t_s, f.kind, f.action, f.message)
    _try(rec.close, summary)
    print(f"flight log: {rec.path}", file=out)
    if args.plot:
        try:
            from offboard.logs.plot import plot_log

            plot_log(rec.path, args.plot)
            print(f"plot: {args.plot}", file=out)
        except ImportError as exc:
            print(f"warning: plotting not available ({exc})", file=sys.stderr)
        except Exception as exc:  # noqa: BLE001 - a failed plot must not change the verdict
            print(f"warning: plot failed: {exc}", file=sys.stderr)


def _try(fn, *a) -> None:
    try:
        fn(*a)
    except Exception as exc:  # noqa: BLE001
        print(f"warning: flight log: {exc}", file=sys.stderr)


# ---- output ------------------------------------------------------------------------------
def json_to_stdout(args) -> bool:
    """True when --json - asked for the JSON on stdout (then everything else goes to stderr)."""
    return getattr(args, "json", None) == "-"


def human_stream(args):
    """Where human-readable lines go: stdout, unless stdout carries the JSON."""
    return sys.stderr if json_to_stdout(args) else sys.stdout


def write_json(path: str | None, s: dict) -> None:
    """Write s as one JSON object to path; '-' means stdout (every command, the same)."""
    if not path:
        return
    text = json.dumps(s, indent=1) + "\n"
    if path == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    try:
        Path(path).write_text(text)
    except OSError as exc:
        raise ConfigError(f"--json {path}: cannot write: {exc.strerror}") from None


class Progress:
    """One live status line, only on a terminal (stderr when stdout carries JSON)."""

    def __init__(self, enabled: bool | None = None, every_s: float = 0.5, stream=None):
        self.stream = stream or sys.stdout
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.every_s = every_s
        self._last = -1e9

    def __call__(self, t: float, mission, metrics) -> None:
        if not self.enabled or t - self._last < self.every_s:
            return
        self._last = t
        err = f"{metrics.error_m:6.3f} m" if math.isfinite(metrics.error_m) else "   -   "
        self.stream.write(f"\r t={t:6.1f} s  {mission.state:<9}  mode={mission.link.mode_name or '?':<13} "
                          f"error={err}   ")
        self.stream.flush()

    def done(self) -> None:
        if self.enabled:
            self.stream.write("\n")


def _when(f: dict) -> str:
    """A failsafe's time as the log and plot show it (vehicle clock), with the servo time."""
    t, ts = f.get("t_s"), f.get("t_servo_s")
    if t is None and ts is None:
        return f"at {f.get('time_s', 0.0):.2f} s"
    parts = [f"at t={t:.2f} s (vehicle)" if t is not None else "before the first sample"]
    if ts is not None:
        parts.append(f"{ts:.2f} s into the servo")
    return ", ".join(parts)


def print_summary(s: dict, stream=None) -> None:
    """The run summary in a few human lines."""
    out = stream or sys.stdout
    fmt = lambda x, u="": "-" if x is None else (f"{x:.3f}{u}" if isinstance(x, float) else f"{x}{u}")  # noqa: E731
    pr = lambda text: print(text, file=out)  # noqa: E731
    from offboard.runtime.report import outcome_text

    pr(f"outcome: {outcome_text(s)}" + (f"  ({s['message']})" if s.get("message") else "")
       + (f"  [judged by {s['position_source']}]" if s.get("position_source") else "")
       + (f"  [controller {s['controller']}]" if s.get("controller") not in (None, "backstepping") else ""))
    pr(f"  final error {fmt(s['final_error_m'], ' m')}, settle time {fmt(s['settle_time_s'], ' s')}, "
       f"peak tilt {fmt(s['peak_tilt_deg'], ' deg')}, min altitude {fmt(s['min_altitude_m'], ' m')}")
    if s.get("velocity_estimate_error_m_s"):
        ve = s["velocity_estimate_error_m_s"]
        pr(f"  velocity the law used vs {s['position_source']}: error median {ve['median']:.3f} m/s, p90 {ve['p90']:.3f} m/s")
    pr(f"  {'targets' if s.get('controller') not in (None, 'backstepping') else 'setpoints'} {s['setpoints_sent']} at {fmt(s['setpoint_rate_hz'], ' Hz')}, "
       f"sim {fmt(s['sim_time_s'], ' s')}, wall {fmt(s['wall_time_s'], ' s')}, "
       f"hover thrust {fmt(s.get('hover_thrust_norm'))} ({s.get('hover_source')})")
    for f in s.get("failsafes", []):
        pr(f"  failsafe {_when(f)}: {f['kind']} -> {f['action']}: {f['message']}")
    if s.get("faults"):
        pr(f"  faults {', '.join(s['faults'])}: {'SAFE' if s.get('safe_state') else 'NOT SAFE'} - "
           f"{s.get('safe_state_message')}")
