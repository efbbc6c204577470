"""The simulated vehicle over MAVLink: lockstep in-memory (`SimVehicle`) and loopback sockets.

Lockstep contract (stable; the link layer builds on it, see sitl/README.md):

    sim = SimVehicle(autopilot="px4" | "ardupilot", seed=0, start_pos_ned_m=(1.5, -1.0, 0.0),
                     hover_error=0.0, **overrides)
    sim.receive(data: bytes) -> None   # MAVLink v1/v2 bytes, any fragmentation, garbage dropped
    sim.advance(dt_s: float) -> bytes  # step 1 kHz physics + autopilot by dt_s, return emitted bytes
    sim.t_s, sim.truth, sim.crashed, sim.landed, sim.mode_name, sim.armed, sim.events
    sim.pilot_set_mode("POSCTL")      # RC stand-in

Messages are built only when a stream is due (never at 1 kHz). Replies to `receive` (ACKs,
PARAM_VALUE, ...) are returned by the next `advance`. Sockets: `UdpServer` (PX4 layout: from
UDP 14580 to 127.0.0.1:14540) and `TcpServer` (ArduPilot layout: TCP 127.0.0.1:5760), both
real-time threads around one SimVehicle, started by `serve(...)`.

This module is the stable import path; the pieces live in sitl.sim (lockstep vehicle),
sitl.endpoint / sitl.streams / sitl.messages (MAVLink side) and sitl.sockets (real time).
"""

from __future__ import annotations

from sitl.sim import AP_TICK_US, PHYSICS_DT_US, SimVehicle, Truth
from sitl.sockets import TcpServer, UdpServer, serve

__all__ = ["AP_TICK_US", "PHYSICS_DT_US", "SimVehicle", "TcpServer", "Truth", "UdpServer", "serve"]
