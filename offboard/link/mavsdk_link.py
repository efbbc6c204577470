"""Old import path of the MAVSDK link (now the package offboard/link/mavsdk/): re-exports."""

from offboard.link.mavsdk import MavsdkLink, PacketSplitter, load_mavsdk, mav_result, rate_command_deg_s, to_mavsdk_url
from offboard.link.mavsdk.logroute import _mavsdk_log, route_mavsdk_log

__all__ = ["MavsdkLink", "PacketSplitter", "load_mavsdk", "mav_result", "rate_command_deg_s", "to_mavsdk_url",
           "route_mavsdk_log", "_mavsdk_log"]
