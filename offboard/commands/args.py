"""Argument parsing shared by the subcommands."""

from __future__ import annotations

import math

from offboard.errors import ConfigError


def parse_vec3(text: str, what: str) -> tuple[float, float, float]:
    """'1,2,-3' -> (1.0, 2.0, -3.0) in metres (NED); ConfigError naming `what` otherwise."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ConfigError(f"{what} must be three finite numbers N,E,D in metres, got {text!r}")
    return v  # type: ignore[return-value]
