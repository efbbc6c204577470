"""Unit and value conversion between our types and MAVSDK's (pure): rad/s -> deg/s for
Offboard.set_attitude_rate (the only place it happens), MAVSDK result enums -> Result,
pymavlink-style addresses -> MAVSDK connection URLs."""

from __future__ import annotations

import math
from typing import Any

from offboard.errors import LinkError
from offboard.link.results import Result
from offboard.types import Command

RAD2DEG = 180.0 / math.pi

# MAVSDK ActionResult / OffboardResult / MavlinkDirectResult / ParamResult names -> Result
_RESULT_MAP = {"SUCCESS": Result.ACCEPTED, "COMMAND_DENIED": Result.DENIED,
               "COMMAND_DENIED_LANDED_STATE_UNKNOWN": Result.DENIED, "COMMAND_DENIED_NOT_LANDED": Result.DENIED,
               "BUSY": Result.TEMPORARILY_REJECTED, "NO_SETPOINT_SET": Result.TEMPORARILY_REJECTED,
               "UNSUPPORTED": Result.UNSUPPORTED, "TIMEOUT": Result.TIMEOUT, "NO_SYSTEM": Result.NO_VEHICLE}


def mav_result(mavsdk_result: Any) -> Result:
    """A MAVSDK result enum (or its name) -> Result (FAILED for anything unmapped)."""
    name = getattr(mavsdk_result, "name", str(mavsdk_result))
    return _RESULT_MAP.get(name, Result.FAILED)


_SCHEMES = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcp": "tcpout", "tcpout": "tcpout", "tcpin": "tcpin"}


def to_mavsdk_url(url: str) -> str:
    """pymavlink-style addresses (udpin:H:P, udpout:H:P, tcp:H:P, /dev/X,BAUD) -> MAVSDK's."""
    if "://" in url:
        return url
    kind, _, rest = url.partition(":")
    if kind in _SCHEMES:
        return f"{_SCHEMES[kind]}://{rest}"
    if url.startswith("/") or url.upper().startswith("COM"):
        dev, _, baud = url.partition(",")
        return f"serial://{dev}:{baud or 57600}"
    raise LinkError(f"cannot translate {url!r} to a MAVSDK connection URL")


def rate_command_deg_s(cmd: Command) -> tuple[float, float, float, float] | None:
    """Command (rad/s FRD, thrust 0..1) -> (roll, pitch, yaw deg/s, thrust) for AttitudeRate;
    None for a non-finite or out-of-range command (nothing may be sent)."""
    try:
        wx, wy, wz = (float(x) for x in cmd.rate_frd_rad_s)
        th = float(cmd.thrust_norm)
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(x) for x in (wx, wy, wz, th)) or not 0.0 <= th <= 1.0:
        return None
    return wx * RAD2DEG, wy * RAD2DEG, wz * RAD2DEG, th
