"""Loopback ports of the simulator's socket layouts: validated before anything binds.

Layouts (sitl.server.serve): PX4 sends from UDP N+40 to the client's UDP N (default 14580 ->
14540, as a real PX4 SITL does); ArduPilot serves TCP N (default 5760, a real ArduPilot SITL's
SERIAL0). A real SITL already running holds those defaults: binding beside it (SO_REUSEADDR)
would put two vehicles with system id 1 on one port, so we probe first and name the port,
what holds it (when /proc says) and the way out (--port).
"""

from __future__ import annotations

import argparse
import errno
import os
import socket
from pathlib import Path

PX4_CLIENT_PORT = 14540   # where PX4 SITL's offboard link sends to (MAVSDK / our link listen)
PX4_LOCAL_OFFSET = 40     # ... from this much higher (14580)
ARDUPILOT_TCP_PORT = 5760
DEFAULT_HOLDERS = {
    ("udp", 14580): "a PX4 SITL sends from it",
    ("udp", 14540): "PX4 SITL clients (MAVSDK, QGroundControl, offboard fly) listen there",
    ("tcp", 5760): "an ArduPilot SITL serves its SERIAL0 there",
}


class PortInUse(Exception):
    """A port of the layout is taken; the message names it and suggests --port."""


def port_number(text: str) -> int:
    """argparse type: an integer 1..65535 (0 would let the OS pick one nobody knows)."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer 1..65535, got {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port {port} is out of range: use 1..65535")
    return port


def layout(autopilot: str, port: int | None, transport: str | None = None) -> list[tuple[str, int, str]]:
    """(protocol, port, role) the simulator's server and its client will use."""
    tr = transport or ("udp" if autopilot == "px4" else "tcp")
    if tr == "udp":
        client = PX4_CLIENT_PORT if port is None else port
        local = client + PX4_LOCAL_OFFSET
        if local > 65535:
            raise argparse.ArgumentTypeError(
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


def holder(proto: str, port: int) -> str | None:
    """The command line of the local process holding proto/port, from /proc (Linux); None
    when it cannot be told (another user's process, no /proc)."""
    try:
        inodes = set()
        for table in (f"/proc/net/{proto}", f"/proc/net/{proto}6"):
            if not os.path.exists(table):
                continue
            for line in Path(table).read_text().splitlines()[1:]:
                f = line.split()
                if len(f) > 9 and int(f[1].rsplit(":", 1)[1], 16) == port and (proto == "udp" or f[3] == "0A"):
                    inodes.add(f[9])
        want = {f"socket:[{i}]" for i in inodes if i != "0"}
        for pid in (p for p in os.listdir("/proc") if p.isdigit()):
            try:
                fds = os.listdir(f"/proc/{pid}/fd")
                if any(os.readlink(f"/proc/{pid}/fd/{fd}") in want for fd in fds):
                    cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                    return f"pid {pid}: {cmd.strip()[:120]}"
            except OSError:
                continue
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_layout(autopilot: str, port: int | None, transport: str | None = None,
                 client_too: bool = True) -> list[str]:
    """Raise PortInUse for the first taken port of the layout (the client's port only when
    client_too: `offboard sitl` leaves it to a client that may already be waiting); return
    notes about the ports not checked but taken."""
    notes = []
    for proto, p, role in layout(autopilot, port, transport):
        if not in_use(proto, p):
            continue
        who = holder(proto, p)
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
