"""Loopback ports of the simulator's socket layouts: validated before anything binds.

Layouts (sitl.server.serve): PX4 sends from UDP N+40 to the client's UDP N (default 14580 ->
14540, as a real PX4 SITL does); ArduPilot serves TCP N (default 5760, a real ArduPilot SITL's
SERIAL0). A real SITL already running holds those defaults: binding beside it (SO_REUSEADDR)
would put two vehicles with system id 1 on one port, so we probe first and name the port,
what holds it (when /proc says) and the way out (--port). Errors are the CLI's PortInUse /
ConfigError (exit status 2).
"""

from __future__ import annotations

import errno
import socket

from offboard.commands.ports import PortInUse, describe_port_holder, port_number  # noqa: F401 - re-exported
from offboard.errors import ConfigError

PX4_CLIENT_PORT = 14540   # where PX4 SITL's offboard link sends to (MAVSDK / our link listen)
PX4_LOCAL_OFFSET = 40     # ... from this much higher (14580)
ARDUPILOT_TCP_PORT = 5760
DEFAULT_HOLDERS = {
    ("udp", 14580): "a PX4 SITL sends from it",
    ("udp", 14540): "PX4 SITL clients (MAVSDK, QGroundControl, offboard fly) listen there",
    ("tcp", 5760): "an ArduPilot SITL serves its SERIAL0 there",
}


def layout(autopilot: str, port: int | None, transport: str | None = None) -> list[tuple[str, int, str]]:
    """(protocol, port, role) the simulator's server and its client will use."""
    tr = transport or ("udp" if autopilot == "px4" else "tcp")
    if tr == "udp":
        client = PX4_CLIENT_PORT if port is None else port
        local = client + PX4_LOCAL_OFFSET
        if local > 65535:
            raise ConfigError(
                f"port {client} is too high for the UDP layout: the simulator sends from port + "
                f"{PX4_LOCAL_OFFSET} = {local} > 65535; use --port {65535 - PX4_LOCAL_OFFSET} or lower")
        return [("udp", local, "the simulator sends from"), ("udp", client, "the client listens on")]
    return [("tcp", ARDUPILOT_TCP_PORT if port is None else port, "the simulator serves")]


def in_use(proto: str, port: int, host: str = "127.0.0.1") -> bool:
    """Whether binding proto/port on host fails because someone holds it. UDP is probed
    without SO_REUSEADDR (a holder with it set would otherwise share silently); TCP with it
    (so a TIME_WAIT left by our last run is not mistaken for a listener)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM if proto == "udp" else socket.SOCK_STREAM)
    try:
        if proto == "tcp":
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((host, port))
        return False
    except OSError as exc:
        return exc.errno in (errno.EADDRINUSE, errno.EACCES)
    finally:
        s.close()


def check_layout(autopilot: str, port: int | None, transport: str | None = None,
                 client_too: bool = True) -> list[str]:
    """Raise PortInUse for the first taken port of the layout (the client's port only when
    client_too: `offboard sitl` leaves it to a client that may already be waiting); return
    notes about the ports not checked but taken."""
    notes = []
    for proto, p, role in layout(autopilot, port, transport):
        if not in_use(proto, p):
            continue
        who = describe_port_holder(p, proto)
        known = DEFAULT_HOLDERS.get((proto, p))
        what = f"{proto.upper()} port {p} ({role}) is in use" + (f" by {who}" if who else "")
        if known:
            what += f"; {known}, so a real SITL is probably running"
        if role == "the client listens on" and not client_too:
            notes.append(what + ": a client is already waiting there (if it is not yours, choose --port)")
            continue
        hint = (f"choose free ports with --port N (the simulator then sends from N+{PX4_LOCAL_OFFSET} to N)"
                if proto == "udp" else "choose another with --port N")
        raise PortInUse(f"{what}; {hint}")
    return notes
