"""`offboard replay LOG`: feed a recorded flight log through the controller offline.

LOG: an offboard log folder (or its flight.jsonl), a MAVLink .tlog, a PX4 .ulg or an
ArduPilot .bin (optionally .xz-compressed). Exit status (offboard/cli.py): 0 when every
recorded command was reproduced (or, for other logs, every command was computed inside the
envelope), also when the log is cut inside its last record (a killed run: a warning says so);
1 on a mismatch or a command outside the envelope; 2 for bad arguments or a missing, empty,
unknown, corrupt or sample-less log (what precedes a corruption is still replayed and reported).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from offboard.commands import common as cs
from offboard.errors import ConfigError

HELP = "feed a recorded flight log through the controller"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="log folder, flight.jsonl, .tlog, .ulg or .bin (.xz accepted)")
    p.add_argument("--config", metavar="F", help="controller config (TOML); default: the log's own, else the defaults")
    p.add_argument("--json", metavar="PATH", help="write the result as JSON here ('-' for stdout)")
    p.add_argument("--camera", choices=("log", "virtual"), default="log",
                   help="image features: from the log / --features file (default) or a virtual camera")
    p.add_argument("--target-ned", type=cs.vec3_arg("--target-ned"), metavar="N,E,D",
                   help="target centre in the log's NED frame (m), for --camera virtual")
    p.add_argument("--features", metavar="CSV", help="side file of bearings (t_s,x0,y0,z0,...) for logs without features")
    p.add_argument("--plot", metavar="PNG", help="also plot the replayed flight to this PNG")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary on stderr")


class ProgressBar:
    """A one-line bar on stderr, only when stderr is a terminal; at most 10 redraws a second."""

    def __init__(self, label: str, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.label = label
        self._last = 0.0

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < 0.1 and done < total:
            return
        self._last = now
        frac = min(1.0, done / total) if total > 0 else 1.0
        n = int(frac * 30)
        self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (30 - n)}] {frac * 100:5.1f}%")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def run(args: argparse.Namespace) -> int:
    from offboard.logs.features import FeatureFile, VirtualCamera
    from offboard.logs.replay import replay, resolve_config
    from offboard.logs.sources import open_log

    if args.camera == "virtual" and not args.target_ned:
        raise ConfigError("--camera virtual needs --target-ned N,E,D (the target centre, m, in the log's NED frame)")
    if args.camera == "virtual" and args.features:
        raise ConfigError("--camera virtual and --features are exclusive: choose one source of image features")
    target = args.target_ned
    source = open_log(args.log)  # LogError: missing, empty, a folder without a log, unknown (exit 2)
    flown = (source.meta or {}).get("controller")
    if flown not in (None, "backstepping"):   # a baseline's flight: no backstepping command to reproduce
        raise ConfigError(f"this log was flown by the {flown} baseline (--controller {flown}); replay recomputes "
                          f"the backstepping law's commands, so there is nothing in it to reproduce (its "
                          f"position / velocity targets are in the log's mavlink.tlog)")
    cfg = resolve_config(source, args.config)
    features = None
    if args.camera == "virtual":
        features = VirtualCamera(cfg, target)  # type: ignore[arg-type]
    elif args.features:
        features = FeatureFile(args.features, len(cfg.target.points_m), cfg.safety.target_timeout_s)
    progress = None if args.quiet else ProgressBar(f"replay {Path(args.log).name}")
    res = replay(source, cfg, features, collect=bool(args.plot), progress=progress)
    out = res.to_json()
    cs.write_json(args.json, out)
    if args.plot:
        from offboard.logs.plot import plot_series

        plot_series(res.series, args.plot, title=f"replay of {Path(args.log).name}")
    if not args.quiet:
        rate = out["samples_per_s"]
        print(f"{res.kind} log {args.log}: {res.samples} samples, {res.steps} commands computed "
              f"({res.holds} holds, {res.steps - res.in_envelope} outside the envelope)"
              + (f"; {res.commands_compared} compared, {res.mismatches} mismatches, "
                 f"max |difference| {res.max_abs_difference:.3g}" if res.commands_compared else "")
              + (f"; {rate:,.0f} samples/s" if rate else ""), file=sys.stderr)
    if res.kind != "offboard" and features is None and res.steps and res.holds == res.steps:
        print(f"offboard replay: all {res.steps} commands are level holds: this .{res.kind} log has no image "
              f"features, so the law never sees the target. Give --camera virtual --target-ned N,E,D "
              f"(the target in the log's NED frame) or --features CSV to compute the servo law.", file=sys.stderr)
    if res.log_error is not None:
        truncated = res.log_error.get("kind") == "truncated"
        print(f"offboard replay: {'warning: ' if truncated else ''}{res.log_error['message']}", file=sys.stderr)
    if res.samples == 0:
        print("offboard replay: no observations in this log (attitude, rates and velocity are all needed)",
              file=sys.stderr)
        return cs.EXIT_INPUT
    if res.log_error is not None and res.log_error.get("kind") != "truncated":
        return cs.EXIT_INPUT
    bad_env = res.steps - res.in_envelope
    return cs.EXIT_OK if res.ok and bad_env == 0 else cs.EXIT_VERDICT
