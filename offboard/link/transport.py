"""Byte transports under the MAVLink link: non-blocking read/write of raw MAVLink bytes.

`open_transport(url)` accepts connection strings as users write them:
  udpin:0.0.0.0:14540     listen (PX4's onboard link sends to 14540); replies go to the sender
  udpout:HOST:PORT        send to HOST:PORT, read the replies on the same socket
  tcp:HOST:5760           connect (ArduPilot SITL serial 0)
  /dev/ttyACM0,921600     serial (pyserial through pymavlink), baud after the comma
`MemoryTransport` carries the bytes to / from a lockstep simulated vehicle instead;
`PacedTransport` drives such a vehicle in real time on the reader's thread (for a link whose
peer runs on wall time: MAVSDK), with writes accepted from any thread.
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time
from typing import Any, Callable, Protocol

from offboard.errors import LinkError

UDP_MAX = 65535


class Transport(Protocol):
    def read(self) -> bytes:
        """Everything available now (b'' when nothing); never blocks, never raises."""

    def write(self, data: bytes) -> None:
        """Send; errors are counted, never raised (the watchdog notices a dead link)."""

    def fileno(self) -> int | None: ...
    def close(self) -> None: ...


class MemoryTransport:
    """In-memory bytes for the lockstep SITL: `feed()` what the vehicle emitted, our writes go
    to `sink` (e.g. `sim.receive`)."""

    def __init__(self, sink: Callable[[bytes], None]):
        self._sink = sink
        self._inbox = bytearray()
        self.errors = 0

    def feed(self, data: bytes) -> None:
        self._inbox += data

    def read(self) -> bytes:
        if not self._inbox:
            return b""
        data = bytes(self._inbox)
        self._inbox.clear()
        return data

    def write(self, data: bytes) -> None:
        try:
            self._sink(data)
        except Exception:  # noqa: BLE001 - a faulty sink is a dead link, not a crash
            self.errors += 1

    def fileno(self) -> int | None:
        return None

    def close(self) -> None:
        self._inbox.clear()


class PacedTransport:
    """A lockstep vehicle (`receive(bytes)`, `advance(dt) -> bytes`, `t_s`) run in real time
    in memory. Every read() first hands the vehicle what was written since, then advances it
    to the clock (by at most max_step_s: after a stall the vehicle runs late rather than
    jumping) and returns what it emitted. The vehicle is only touched on the reader's thread;
    write() may come from any thread (MAVSDK's). `filter_in` / `filter_out` (bytes -> bytes)
    can sit on the wire (fault injection)."""

    def __init__(self, vehicle: Any, clock: Callable[[], float] = time.monotonic, speed: float = 1.0,
                 max_step_s: float = 0.05, filter_in: Callable[[bytes], bytes] | None = None,
                 filter_out: Callable[[bytes], bytes] | None = None):
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.vehicle = vehicle
        self.clock = clock
        self.speed = speed
        self.max_step_s = max_step_s
        self.filter_in, self.filter_out = filter_in, filter_out
        self.errors = 0
        self.closed = False
        self._outbox = bytearray()          # written, not yet handed to the vehicle
        self._lock = threading.Lock()
        self._last: float | None = None

    def read(self) -> bytes:
        if self.closed:
            return b""
        try:
            with self._lock:
                data = bytes(self._outbox)
                self._outbox.clear()
            if data:
                self.vehicle.receive(data)
            now = self.clock()
            dt = 0.0 if self._last is None else min(self.max_step_s, max(0.0, now - self._last)) * self.speed
            self._last = now
            out = self.vehicle.advance(dt) if dt > 0.0 else b""
            if out and self.filter_in is not None:
                out = self.filter_in(out)
            return bytes(out or b"")
        except Exception:  # noqa: BLE001 - a faulty vehicle is a dead link, not a crash
            self.errors += 1
            return b""

    def write(self, data: bytes) -> None:
        if self.closed:
            return
        try:
            if self.filter_out is not None:
                data = self.filter_out(data)
            if data:
                with self._lock:
                    self._outbox += data
        except Exception:  # noqa: BLE001
            self.errors += 1

    def fileno(self) -> int | None:
        return None

    def close(self) -> None:
        self.closed = True
        with self._lock:
            self._outbox.clear()


class UdpTransport:
    """UDP socket. Listening (udpin) replies to whoever sent last; udpout sends to a fixed peer."""

    def __init__(self, host: str, port: int, listen: bool):
        self.listen = listen
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.peer: tuple[str, int] | None = None
        self.errors = 0
        try:
            if listen:
                self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self.sock.bind((host, port))
            else:
                self.peer = (socket.gethostbyname(host), port)
                self.sock.bind(("0.0.0.0" if host not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"cannot open UDP {'listen' if listen else 'send'} socket {host}:{port}: {exc}") from exc
        self.sock.setblocking(False)

    def read(self) -> bytes:
        chunks = []
        for _ in range(256):  # bounded: a flood cannot starve the loop
            try:
                data, addr = self.sock.recvfrom(UDP_MAX)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.errors += 1  # ECONNREFUSED after sending to a closed port, etc.
                break
            if self.listen:
                self.peer = addr
            chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        if self.peer is None:
            return  # nobody has spoken to us yet
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            self.errors += 1

    def fileno(self) -> int | None:
        return self.sock.fileno()

    def close(self) -> None:
        self.sock.close()


class TcpTransport:
    """TCP client (ArduPilot SITL's serial 0 on 5760). A closed peer reads as silence."""

    def __init__(self, host: str, port: int, timeout_s: float = 5.0):
        self.errors = 0
        self.closed = False
        try:
            self.sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as exc:
            raise LinkError(f"cannot connect to tcp:{host}:{port}: {exc}") from exc
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.setblocking(False)

    def read(self) -> bytes:
        if self.closed:
            return b""
        chunks = []
        for _ in range(64):
            try:
                data = self.sock.recv(UDP_MAX)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.errors += 1
                self.closed = True
                break
            if not data:
                self.closed = True  # EOF: the peer went away
                break
            chunks.append(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        if self.closed:
            return
        try:
            self.sock.sendall(data)
        except (BlockingIOError, InterruptedError):
            self.errors += 1  # send buffer full: drop rather than block the loop
        except OSError:
            self.errors += 1
            self.closed = True

    def fileno(self) -> int | None:
        return None if self.closed else self.sock.fileno()

    def close(self) -> None:
        self.closed = True
        self.sock.close()


class SerialTransport:
    """Serial port through pymavlink's mavserial (pyserial), non-blocking reads."""

    def __init__(self, device: str, baud: int):
        self.errors = 0
        try:
            from pymavlink import mavutil

            self.conn = mavutil.mavserial(device, baud=baud)
        except Exception as exc:  # noqa: BLE001 - any open failure is a LinkError for the user
            raise LinkError(f"cannot open serial {device} at {baud} baud: {exc}") from exc

    def read(self) -> bytes:
        try:
            return bytes(self.conn.port.read(4096))
        except Exception:  # noqa: BLE001
            self.errors += 1
            return b""

    def write(self, data: bytes) -> None:
        try:
            self.conn.port.write(data)
        except Exception:  # noqa: BLE001
            self.errors += 1

    def fileno(self) -> int | None:
        try:
            return self.conn.port.fileno()
        except Exception:  # noqa: BLE001
            return None

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass


def _host_port(rest: str, url: str) -> tuple[str, int]:
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise LinkError(f"bad connection string {url!r}: expected HOST:PORT after the scheme")
    return host, int(port)


def open_transport(url: str) -> Transport:
    """Open a transport from a user connection string (see the module doc)."""
    url = url.strip()
    for scheme in ("udpin:", "udpout:", "udp:", "tcp:"):
        if url.startswith(scheme):
            host, port = _host_port(url[len(scheme):].lstrip("/"), url)
            if scheme == "tcp:":
                return TcpTransport(host, port)
            return UdpTransport(host, port, listen=scheme in ("udpin:", "udp:"))
    if url.startswith("/dev/") or url.upper().startswith("COM") or os.path.exists(url.split(",")[0]):
        device, _, baud = url.partition(",")
        if baud and not baud.isdigit():
            raise LinkError(f"bad baud rate in {url!r}")
        return SerialTransport(device, int(baud or 57600))
    raise LinkError(f"unsupported connection string {url!r}: use udpin:HOST:PORT, udpout:HOST:PORT, "
                    "tcp:HOST:PORT or /dev/ttyXXX,BAUD")


__all__ = ["Transport", "MemoryTransport", "PacedTransport", "UdpTransport", "TcpTransport", "SerialTransport",
           "open_transport"]
