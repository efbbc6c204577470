"""Typed errors. Each subclasses a built-in so callers can catch either."""


class OffboardError(Exception):
    """Base of every error this package raises on purpose."""


class ConfigError(OffboardError, ValueError):
    """A configuration value is unknown, mistyped or out of range; the message names the key."""


class GeometryError(OffboardError, ValueError):
    """Target geometry is degenerate (no points, coincident points, non-finite values)."""


class LinkError(OffboardError, RuntimeError):
    """The MAVLink link failed: no heartbeat, malformed traffic, timeouts."""


class ParamNotApplied(LinkError):
    """A safety parameter (the offboard-loss timeout, ArduPilot GUID_OPTIONS) was not applied:
    refused, a type mismatch, or the read-back differs. `name` is the parameter."""

    def __init__(self, message: str, name: str = ""):
        super().__init__(message)
        self.name = name


class LogError(OffboardError, ValueError):
    """A flight log is truncated or corrupt; carries the byte offset where reading stopped."""

    def __init__(self, message: str, offset: int | None = None):
        super().__init__(message)
        self.offset = offset
