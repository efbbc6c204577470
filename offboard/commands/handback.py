"""--handback MODE for the flight commands (sim, fly): the generic mode to hand the vehicle to
at the end ('hold', the default, lets the autopilot's dialect and the RC decide:
offboard/runtime/hold.py). A mode that does not hold position without a pilot on the sticks
(ArduPilot LOITER with no pilot descends and lands) is refused, before anything connects."""

from __future__ import annotations

import argparse

from offboard import dialect as dialects
from offboard.errors import ConfigError
from offboard.runtime.hold import handback_refusal


def add_handback_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--handback", default="hold", metavar="MODE",
                   help="mode to hand the vehicle to at the end: hold (default: BRAKE then GUIDED on "
                        "ArduPilot, LOITER only with a pilot's throttle at mid-stick; AUTO.LOITER on PX4), "
                        "brake, guided (ArduPilot), loiter (PX4); refused when it does not hold alone")


def handback_params(args, autopilot: str | None) -> dict:
    """MissionParams keyword arguments (ConfigError, exit 2, on a mode that cannot hold without
    a pilot on `autopilot`, or on any autopilot when it is not known yet)."""
    mode = str(getattr(args, "handback", "hold") or "hold").lower()
    ds = [dialects.by_name(autopilot)] if autopilot in dialects.DIALECTS else list(dialects.DIALECTS.values())
    why = handback_refusal(mode, ds)
    if why is not None:
        raise ConfigError(why)
    return {"handback": mode}
