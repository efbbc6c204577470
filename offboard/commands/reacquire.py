"""--reacquire N / --reacquire-window S for the flight commands (sim, fly): after a target-lost
failsafe, hold level in offboard and re-engage the servo if the target comes back within the
window (offboard/runtime/machine.py MissionParams.reacquire_max / reacquire_window_s).
Off by default: a target loss then hands back at once (hold:target-lost), as it always did."""

from __future__ import annotations

import argparse

from offboard.errors import ConfigError


def add_reacquire_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--reacquire", type=int, default=0, metavar="N",
                   help="after a target-lost failsafe, re-engage up to N times when the target is seen "
                        "again within --reacquire-window (default 0: hand back at once)")
    p.add_argument("--reacquire-window", type=float, default=3.0, metavar="S",
                   help="how long the level hold waits for the target to come back (s, default 3)")


def reacquire_params(args) -> dict:
    """MissionParams keyword arguments (ConfigError on a bad value)."""
    if not 0 <= args.reacquire <= 100:
        raise ConfigError(f"--reacquire must be within 0..100, got {args.reacquire}")
    if not 0.0 < args.reacquire_window <= 60.0:
        raise ConfigError(f"--reacquire-window must be within (0, 60] s, got {args.reacquire_window:g}")
    return {"reacquire_max": args.reacquire, "reacquire_window_s": args.reacquire_window}
