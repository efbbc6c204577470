"""MAVSDK's plugin and value classes, and attaching them to a found System (caller's thread)."""

from __future__ import annotations

from typing import Any

from offboard.errors import LinkError
from offboard.link.mavsdk.telemetry import TelemetryCache


def load_mavsdk():
    """The mavsdk module, or LinkError saying it is needed."""
    try:
        import mavsdk  # noqa: PLC0415
    except ImportError as exc:
        raise LinkError(f"--link mavsdk needs the mavsdk package ({exc})") from None
    return mavsdk


def real_plugin_classes() -> dict[str, Any]:
    """The mavsdk package's classes (a test injects fakes with the same surface instead)."""
    from mavsdk.plugins.action.action import Action  # noqa: PLC0415 - only with a real mavsdk
    from mavsdk.plugins.mavlink_direct.mavlink_direct import MavlinkDirect, MavlinkMessage
    from mavsdk.plugins.offboard.offboard import AttitudeRate, Offboard
    from mavsdk.plugins.param.param import Param
    from mavsdk.plugins.telemetry.telemetry import Telemetry
    return {"telemetry": Telemetry, "action": Action, "param": Param, "direct": MavlinkDirect,
            "offboard": Offboard, "AttitudeRate": AttitudeRate, "MavlinkMessage": MavlinkMessage}


def attach(classes: dict[str, Any], system, cache: TelemetryCache, use_imu: bool) -> dict[str, Any]:
    """Build the plugins for `system` and subscribe the cache's callbacks; the plugins by role."""
    tel, md = classes["telemetry"](system), classes["direct"](system)
    plugins = {"telemetry": tel, "action": classes["action"](system), "param": classes["param"](system),
               "direct": md}
    tel.subscribe_attitude_quaternion(cache.on_quat)
    tel.subscribe_attitude_angular_velocity_body(cache.on_rates)
    tel.subscribe_position_velocity_ned(cache.on_posvel)
    if use_imu:
        tel.subscribe_imu(cache.on_imu)
    md.subscribe_message("HEARTBEAT", cache.on_heartbeat)
    return plugins
