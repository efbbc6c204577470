"""Real-time servers on loopback around one `SimVehicle`: PX4's UDP layout and ArduPilot's TCP.

`UdpServer` (PX4 layout: from UDP 14580 to 127.0.0.1:14540, replies to the last sender) and
`TcpServer` (ArduPilot layout: TCP 127.0.0.1:5760, the clock waits for the first client), both
background threads that advance the vehicle against the wall clock; `serve(...)` starts one.
Addresses are loopback only (127.0.0.1).
"""

from __future__ import annotations

import math
import select
import socket
import threading
import time
from typing import Any

from sitl.sim import SimVehicle


class _RealTime:
    """Advance a SimVehicle against the wall clock (times `speed`) in a background thread."""

    tick_s = 0.001

    def __init__(self, sim: SimVehicle, speed: float = 1.0):
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.sim = sim
        self.speed = speed
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.lock = threading.Lock()
        self.running_clock = True

    def start(self) -> "_RealTime":
        self._open()
        self._thread = threading.Thread(target=self._run, name=type(self).__name__, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._close()

    def __enter__(self) -> "_RealTime":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            self._poll(self.tick_s)
            now = time.monotonic()
            dt = min(0.05, now - last) * self.speed
            last = now
            if self.running_clock:
                with self.lock:
                    out = self.sim.advance(dt)
                if out:
                    self._send(out)

    def feed(self, data: bytes) -> None:
        with self.lock:
            self.sim.receive(data)

    # transport hooks
    def _open(self) -> None: ...
    def _close(self) -> None: ...
    def _poll(self, timeout_s: float) -> None: ...
    def _send(self, data: bytes) -> None: ...


class UdpServer(_RealTime):
    """PX4 layout: send from UDP local_port (14580) to remote (127.0.0.1:14540); replies go to
    the last sender, as PX4 switches its partner to whoever talks to it."""

    def __init__(self, sim: SimVehicle, local_port: int = 14580, remote_port: int = 14540,
                 host: str = "127.0.0.1", speed: float = 1.0):
        super().__init__(sim, speed)
        self.host, self.local_port = host, local_port
        self.remote = (host, remote_port)
        self.sock: socket.socket | None = None

    def _open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.local_port))
        s.setblocking(False)
        self.local_port = s.getsockname()[1]
        self.sock = s

    def _close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def _poll(self, timeout_s: float) -> None:
        s = self.sock
        r, _, _ = select.select([s], [], [], timeout_s)
        if not r:
            return
        for _ in range(256):
            try:
                data, addr = s.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:     # ICMP port unreachable bubbles up here on Linux
                return
            self.remote = addr
            self.feed(data)

    def _send(self, data: bytes) -> None:
        # one datagram per MAVLink packet would be closest to PX4; a few packets per
        # datagram is what pymavlink/MAVSDK parse just as well and costs fewer syscalls
        try:
            for i in range(0, len(data), 1200):
                self.sock.sendto(data[i:i + 1200], self.remote)
        except OSError:
            pass     # nobody listening yet


class TcpServer(_RealTime):
    """ArduPilot layout: serve TCP host:port (5760); the clock waits for the first client,
    as the ArduPilot SITL does; several clients share the same byte stream."""

    def __init__(self, sim: SimVehicle, port: int = 5760, host: str = "127.0.0.1",
                 speed: float = 1.0, wait_for_client: bool = True):
        super().__init__(sim, speed)
        self.host, self.port = host, port
        self.listener: socket.socket | None = None
        self.clients: list[socket.socket] = []
        self.running_clock = not wait_for_client

    def _open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.port))
        s.listen(4)
        s.setblocking(False)
        self.port = s.getsockname()[1]
        self.listener = s

    def _close(self) -> None:
        for c in self.clients:
            c.close()
        self.clients.clear()
        if self.listener is not None:
            self.listener.close()
            self.listener = None

    def _poll(self, timeout_s: float) -> None:
        socks = [self.listener, *self.clients]
        try:
            r, _, _ = select.select(socks, [], [], timeout_s)
        except (OSError, ValueError):
            return
        for s in r:
            if s is self.listener:
                try:
                    c, _ = s.accept()
                    c.setblocking(False)
                    c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    self.clients.append(c)
                    self.running_clock = True
                except OSError:
                    pass
                continue
            try:
                data = s.recv(65536)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                data = b""
            if not data:
                self._drop(s)
                continue
            self.feed(data)

    def _drop(self, c: socket.socket) -> None:
        try:
            c.close()
        finally:
            if c in self.clients:
                self.clients.remove(c)

    def _send(self, data: bytes) -> None:
        for c in list(self.clients):
            try:
                c.sendall(data)
            except (BlockingIOError, InterruptedError):
                pass       # a slow client loses bytes rather than stalling the vehicle
            except OSError:
                self._drop(c)


def serve(autopilot: str = "px4", port: int | None = None, remote_port: int | None = None,
          speed: float = 1.0, seed: int = 0, transport: str | None = None, **kw: Any) -> _RealTime:
    """Start a real-time server for a new SimVehicle and return it (call .stop() when done).

    PX4 defaults to UDP from 14580 to 127.0.0.1:14540 (port = the client's port, 14540);
    ArduPilot defaults to TCP 127.0.0.1:5760 (port = the listening port). `transport` 'udp' or
    'tcp' overrides the flavour's layout (UDP for ArduPilot sends to `port` from port + 40).
    """
    sim = SimVehicle(autopilot, seed=seed, **kw)
    tr = transport or ("udp" if autopilot == "px4" else "tcp")
    if tr == "udp":
        remote = port if port is not None else (remote_port or 14540)
        local = remote + 40 if port is not None else 14580
        return UdpServer(sim, local_port=local, remote_port=remote, speed=speed).start()
    if tr == "tcp":
        return TcpServer(sim, port=5760 if port is None else port, speed=speed).start()
    raise ValueError(f"unknown transport {transport!r}; choose 'udp' or 'tcp'")
