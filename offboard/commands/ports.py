"""Ports and connection URLs as users type them: range checks naming the port, the process
holding a port that is taken (Linux /proc), serial needing pyserial.

Every error is a ConfigError (exit status 2): the user fixes it with --port or --connect.
"""

from __future__ import annotations

import argparse
import errno
import os
from pathlib import Path

from offboard.errors import ConfigError, LinkError


class PortInUse(ConfigError):
    """A local port this run must bind is taken; the message names it and its holder."""

    label = "port in use"


def port_number(text: str) -> int:
    """argparse `type=` for --port: a whole number 1..65535 (0 would mean 'any free port',
    which nobody could then connect to)."""
    try:
        port = int(str(text).strip(), 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be a whole number 1-65535, got {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port {port} is out of range: ports are 1-65535")
    return port


def add_port_argument(p: argparse.ArgumentParser, default: int | None = None, help_text: str = "") -> None:
    p.add_argument("--port", type=port_number, default=default, metavar="PORT",
                   help=help_text or "loopback port (1-65535; default: the autopilot's usual one)")


def _proc_sockets(port: int, proto: str) -> set[int]:
    """Inodes of local sockets bound to `port` (TCP: listening or connected; UDP: bound)."""
    inodes: set[int] = set()
    for name in ((proto, proto + "6")):
        try:
            lines = Path("/proc/net", name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) < 10:
                continue
            try:
                local_port = int(cols[1].rsplit(":", 1)[1], 16)
            except (IndexError, ValueError):
                continue
            if local_port == port and (proto == "udp" or cols[3] == "0A"):  # 0A: TCP LISTEN
                inodes.add(int(cols[9]))
    return inodes


def describe_port_holder(port: int, proto: str = "udp") -> str | None:
    """'pid 1234 (px4)' for the process holding port/proto, when this user may see it; None
    when unknown (not Linux, another user's process, or nobody)."""
    inodes = _proc_sockets(port, proto)
    if not inodes:
        return None
    targets = {f"socket:[{i}]" for i in inodes}
    try:
        pids = [d for d in os.listdir("/proc") if d.isdigit()]
    except OSError:
        return None
    for pid in pids:
        fd_dir = f"/proc/{pid}/fd"
        try:
            fds = os.listdir(fd_dir)
        except OSError:
            continue
        for fd in fds:
            try:
                if os.readlink(f"{fd_dir}/{fd}") in targets:
                    try:
                        comm = Path(f"/proc/{pid}/comm").read_text().strip()
                    except OSError:
                        comm = "?"
                    return f"pid {pid} ({comm})"
            except OSError:
                continue
    return "another user's process"


def port_in_use(port: int, proto: str, what: str = "") -> PortInUse:
    holder = describe_port_holder(port, proto)
    held = f" by {holder}" if holder else ""
    hint = " (a running PX4 or ArduPilot SITL uses the same defaults)" if port in (14540, 14550, 5760) else ""
    return PortInUse(f"{what or 'port'} {port}/{proto} is already in use{held}{hint}: "
                     f"choose another with --port")


def _scheme_port(url: str) -> tuple[str, str, int] | None:
    """(scheme, host, port) of a network URL, None for a serial device. ConfigError when the
    port is not a number 1..65535 (naming it)."""
    for scheme in ("udpin:", "udpout:", "udp:", "tcpin:", "tcp:"):
        if url.startswith(scheme):
            rest = url[len(scheme):].lstrip("/")
            host, sep, port = rest.rpartition(":")
            if not sep or not host:
                raise ConfigError(f"--connect {url!r}: expected {scheme}HOST:PORT")
            try:
                n = port_number(port)
            except argparse.ArgumentTypeError as exc:
                raise ConfigError(f"--connect {url!r}: {exc}") from None
            return scheme.rstrip(":"), host, n
    return None


def check_connect_url(url: str) -> None:
    """Validate a --connect URL before anything opens: port range, and for a serial device
    that pyserial is installed (pymavlink's serial support needs it)."""
    url = url.strip()
    if "://" in url:  # a MAVSDK-style URL (udpin://, serial://): MAVSDK checks it itself
        return
    if _scheme_port(url) is not None:
        return
    device = url.split(",")[0]
    if device.startswith("/dev/") or device.upper().startswith("COM") or os.path.exists(device):
        try:
            import serial  # noqa: F401 - pyserial
        except ImportError:
            raise ConfigError(f"--connect {url!r} is a serial port, which needs pyserial: "
                              "pip install pyserial") from None
        if "," in url and not url.split(",", 1)[1].isdigit():
            raise ConfigError(f"--connect {url!r}: the baud rate after the comma must be a number")
        return
    raise ConfigError(f"--connect {url!r}: use udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT "
                      "or a serial device /dev/ttyXXX[,BAUD]")


def open_link_transport(url: str):
    """open_transport(url) with the errors a user can fix turned into ConfigErrors: a port in
    use names the port and its holder and suggests --port."""
    from offboard.link.transport import open_transport

    check_connect_url(url)
    try:
        return open_transport(url)
    except LinkError as exc:
        cause = exc.__cause__
        parsed = _scheme_port(url.strip())
        if isinstance(cause, OSError) and cause.errno == errno.EADDRINUSE and parsed is not None:
            raise port_in_use(parsed[2], "tcp" if parsed[0].startswith("tcp") else "udp",
                              "--connect port") from None
        raise
