"""--controller for the flight commands (`fly`, `sim`): which law flies, and its construction.

backstepping (default) is the product's law (body rates + thrust, generic "offboard"); ibvs and
pbvs are the baselines (offboard.baselines: velocity / position targets the autopilot's own
controllers fly, generic "guided"), through the same Mission, failsafes, link and log. The
PBVS pose solver (offboard.vision.pnp.pad_pose, OpenCV) is imported here, in the shell, and
injected: the core never imports cv2. What cannot run is refused before anything connects
(ConfigError: exit 2) with the reason.
"""

from __future__ import annotations

import argparse

from offboard.baselines.factory import CONTROLLERS, make_baseline
from offboard.errors import ConfigError

HELP = ("the law that flies: backstepping (default: the product's, body rates + thrust), ibvs (kinematic "
        "image-based baseline: velocity targets) or pbvs (pose-based baseline, solvePnP: position targets); "
        "the baselines are flown by the autopilot's position controller (PX4 OFFBOARD, ArduPilot GUIDED)")


def add_controller_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", choices=CONTROLLERS, default="backstepping", help=HELP)


def is_baseline(args) -> bool:
    return getattr(args, "controller", "backstepping") != "backstepping"


def check_controller_args(args) -> None:
    """Flag combinations a baseline cannot fly, refused with the reason (ConfigError, exit 2)."""
    if not is_baseline(args):
        return
    c = args.controller
    if getattr(args, "teach", None):
        raise ConfigError(f"--teach records the goal and never servos: --controller {c} has nothing to fly "
                          "(teach first, then fly the written [desired] fragment with --config)")


def build_law(args, cfg):
    """None for backstepping, else the baseline for cfg (its metric goal: cfg.desired.position_m
    about the target, the pad model cfg.target.points_m). ConfigError when it cannot run."""
    if not is_baseline(args):
        return None
    c = args.controller
    solver = None
    if c == "pbvs":
        if len(cfg.target.points_m) < 4:
            raise ConfigError(f"--controller pbvs solves the pad's pose from >= 4 target points; the config "
                              f"has {len(cfg.target.points_m)}")
        try:
            from offboard.vision.pnp import pad_pose
        except ImportError as exc:
            raise ConfigError(f"--controller pbvs needs OpenCV for the pad's pose (offboard.vision.pnp): {exc}") from None
        solver = pad_pose
    if c == "ibvs" and len(cfg.target.points_m) < 2:
        raise ConfigError("--controller ibvs needs >= 2 target points (4 degrees of freedom)")
    try:
        return make_baseline(c, cfg.baseline_params(), solver=solver)
    except (ValueError, ZeroDivisionError) as exc:
        raise ConfigError(f"--controller {c}: {exc}") from None

