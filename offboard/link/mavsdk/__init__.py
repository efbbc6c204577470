"""The MAVSDK link as a package of parts with one job each (see link.py's docstring)."""

from offboard.link.mavsdk.link import MavsdkLink

__all__ = ["MavsdkLink"]
