"""`offboard land`: precision landing on the target; `fly --land` and `sim --land` use the same flag.

What a PX4 or ArduPilot user expects of "land" is the vehicle coming down now, where it is
(NAV_LAND, LAND mode); with a pad in view, PX4's Precision Land mode: over the pad, then down.
`offboard land` is that: `offboard fly --land` (same options; without --takeoff the vehicle is
already flying): acquire the target, servo over it until settled on the servo's own estimate,
descend along the [land] profile, touch down, cut the thrust and disarm
(offboard/runtime/landing.py). The profile's gain check (every height, runtime/descent.py)
must pass like check-gains, or the flight is refused (exit 2; `sim --force` flies anyway).
"""

from __future__ import annotations

import argparse
import sys

HELP = "land on the target: fly --land (servo over the pad, descend, touch down, disarm)"


def add_land_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--land", action="store_true",
                   help="after the servo settles, descend onto the target along the [land] profile, "
                        "touch down and disarm (outcome landed | landed:off-pad)")


def profile_failures(cfg) -> list[str]:
    """The gain checker's failures at each height of the landing profile ([] when all pass)."""
    from offboard.runtime.descent import check_profile
    from offboard.runtime.landing import profile_params

    out = []
    for h, rep in check_profile(cfg.gain_check_params(), profile_params(cfg)):
        out += [f"at {h:.2f} m: {line}" for line in rep.failures()]
    return out


def refuse_bad_profile(cfg, force: bool, prog: str) -> bool:
    """True when the landing profile's gain check fails and the flight must not start."""
    fails = profile_failures(cfg)
    if not fails:
        return False
    lines = "\n".join(f"  {line}" for line in fails)
    if force:
        print(f"{prog}: warning: the landing profile fails the gain checker (--force):\n{lines}", file=sys.stderr)
        return False
    print(f"{prog}: the gains do not pass the gain checker along the landing profile:\n{lines}\n"
          "refusing to land", file=sys.stderr)
    return True


def add_arguments(p: argparse.ArgumentParser) -> None:
    from offboard.commands import fly

    fly.add_arguments(p)
    p.set_defaults(land=True)


def run(args) -> int:
    from offboard.commands import fly

    args.land = True
    return fly.run(args)
