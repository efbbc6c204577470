"""Shared pieces of `offboard sim` and `offboard fly`: logging flags, progress, summary, JSON."""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
from pathlib import Path



def add_common_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="F", help="TOML config (default: the built-in defaults)")
    p.add_argument("--duration", type=float, default=40.0, metavar="S",
                   help="longest servo time before handing back (s, default 40)")
    p.add_argument("--json", metavar="PATH", help="write the run summary as one JSON object")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--log", metavar="PATH", help="flight log folder (default: ./flight-logs/<date-time>)")
    g.add_argument("--no-log", action="store_true", help="do not record a flight log")
    p.add_argument("--plot", metavar="PATH", help="plot the flight log to this PNG afterwards")


def open_recorder(args, cfg, meta: dict):
    """FlightRecorder per --log/--no-log, or None. A missing logs package is a warning."""
    if args.no_log:
        return None
    try:
        from offboard.logs.recorder import FlightRecorder
    except ImportError as exc:
        print(f"warning: flight recorder not available ({exc}); flying without a log", file=sys.stderr)
        return None
    path = args.log or str(Path("flight-logs") / datetime.datetime.now().strftime("%Y%m%d-%H%M%S"))
    return FlightRecorder(path, cfg, meta)


def close_recorder(rec, mission, summary: dict, args) -> None:
    if rec is None:
        return
    for t in mission.transitions:
        _try(rec.transition, t.t_s, t.src, t.dst, t.reason)
    for f in mission.failsafes:
        _try(rec.failsafe, f.t_s, f.kind, f.action, f.message)
    _try(rec.close, summary)
    print(f"flight log: {rec.path}")
    if args.plot:
        try:
            from offboard.logs.plot import plot_log

            plot_log(rec.path, args.plot)
            print(f"plot: {args.plot}")
        except ImportError as exc:
            print(f"warning: plotting not available ({exc})", file=sys.stderr)
        except Exception as exc:  # noqa: BLE001 - a failed plot must not change the verdict
            print(f"warning: plot failed: {exc}", file=sys.stderr)


def _try(fn, *a) -> None:
    try:
        fn(*a)
    except Exception as exc:  # noqa: BLE001
        print(f"warning: flight log: {exc}", file=sys.stderr)


class Progress:
    """One live status line, only on a terminal."""

    def __init__(self, enabled: bool | None = None, every_s: float = 0.5):
        self.enabled = sys.stdout.isatty() if enabled is None else enabled
        self.every_s = every_s
        self._last = -1e9

    def __call__(self, t: float, mission, metrics) -> None:
        if not self.enabled or t - self._last < self.every_s:
            return
        self._last = t
        err = f"{metrics.error_m:6.3f} m" if math.isfinite(metrics.error_m) else "   -   "
        sys.stdout.write(f"\r t={t:6.1f} s  {mission.state:<9}  mode={mission.link.mode_name or '?':<13} error={err}   ")
        sys.stdout.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stdout.write("\n")


def print_summary(s: dict) -> None:
    fmt = lambda x, u="": "-" if x is None else (f"{x:.3f}{u}" if isinstance(x, float) else f"{x}{u}")  # noqa: E731
    print(f"outcome: {s['outcome']}" + (f"  ({s['message']})" if s.get("message") else ""))
    print(f"  final error {fmt(s['final_error_m'], ' m')}, settle time {fmt(s['settle_time_s'], ' s')}, "
          f"peak tilt {fmt(s['peak_tilt_deg'], ' deg')}, min altitude {fmt(s['min_altitude_m'], ' m')}")
    print(f"  setpoints {s['setpoints_sent']} at {fmt(s['setpoint_rate_hz'], ' Hz')}, "
          f"sim {fmt(s['sim_time_s'], ' s')}, wall {fmt(s['wall_time_s'], ' s')}, "
          f"hover thrust {fmt(s.get('hover_thrust_norm'))} ({s.get('hover_source')})")
    for f in s["failsafes"]:
        print(f"  failsafe at {f['time_s']:.2f} s: {f['kind']} -> {f['action']}: {f['message']}")
    if s.get("faults"):
        print(f"  faults {', '.join(s['faults'])}: {'SAFE' if s.get('safe_state') else 'NOT SAFE'} - {s.get('safe_state_message')}")


def write_json(path: str | None, s: dict) -> None:
    if path:
        Path(path).write_text(json.dumps(s, indent=1) + "\n")
