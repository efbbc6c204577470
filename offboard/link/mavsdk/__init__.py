"""The MAVSDK link as a package of parts with one job each (see link.py's docstring)."""

from offboard.link.mavsdk.convert import mav_result, rate_command_deg_s, to_mavsdk_url
from offboard.link.mavsdk.link import MavsdkLink
from offboard.link.mavsdk.plugins import load_mavsdk
from offboard.link.mavsdk.raw import PacketSplitter

__all__ = ["MavsdkLink", "PacketSplitter", "load_mavsdk", "mav_result", "rate_command_deg_s", "to_mavsdk_url"]
