"""The raw byte bridge between one of our Transports and MAVSDK's `raw://` connection.

Bytes read from the transport go to MAVSDK (pass_received_raw_bytes) first, then to the
recorder's on_rx split into whole packets (one per call, as PymavlinkLink does: the .tlog).
Bytes MAVSDK wants sent (subscribe_raw_bytes_to_be_sent, on MAVSDK's thread) go to the
transport and on_tx, under one lock. A transport with a file descriptor is read by a reader
thread (select on its fd: MAVSDK sees a sample as soon as it arrives, as with its own socket);
one without (MemoryTransport, PacedTransport) is read on the caller's thread by pump().
Recorder times are the injected clock's (the runtime's driving clock).
"""

from __future__ import annotations

import select
import threading
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link.transport import Transport


class PacketSplitter:
    """Raw bytes (any fragmentation) -> whole MAVLink packets (CRC-checked by pymavlink's
    parser, unknown ids and garbage dropped and counted in `bad`). Not thread-safe: one per
    direction."""

    def __init__(self):
        self.mav = mavlink.MAVLink(None)
        self.mav.robust_parsing = True
        self.bad = 0

    def split(self, data: bytes) -> list[bytes]:
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - robust_parsing should prevent this
            self.bad += 1
            self.mav = mavlink.MAVLink(None)
            self.mav.robust_parsing = True
            return []
        out = []
        for m in msgs:
            if m.get_msgId() < 0:
                self.bad += 1
                continue
            out.append(bytes(m.get_msgbuf()))
        return out


def _record(rec: Callable[[float, bytes], None] | None, splitter: PacketSplitter, now_s: float, data: bytes) -> None:
    if rec is None:
        return
    for pkt in splitter.split(data):
        try:
            rec(now_s, pkt)
        except Exception:  # noqa: BLE001 - the recorder must not stop the link
            pass


class RawBridge:
    """Moves bytes between `transport` and MAVSDK (`drone`). hooks.on_rx / hooks.on_tx (the
    link's attributes) are read at each use: the recorder may be attached after construction."""

    def __init__(self, transport: Transport, drone, clock: Callable[[], float], hooks: Any,
                 threaded: bool | None = None, on_error: Callable[[], None] | None = None):
        self.transport = transport
        self.drone = drone
        self.clock = clock
        self.hooks = hooks
        self.on_error = on_error
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.closed = False
        self.threaded = transport.fileno() is not None if threaded is None else threaded
        self.thread: threading.Thread | None = None
        self._tx_lock = threading.Lock()
        self._rx_split = PacketSplitter()   # reader's thread (or the caller's)
        self._tx_split = PacketSplitter()   # under _tx_lock
        self._stop = threading.Event()
        self.subscription = drone.subscribe_raw_bytes_to_be_sent(self.send_from_mavsdk)

    def send_from_mavsdk(self, data: bytes) -> None:
        """MAVSDK wants these bytes sent (its thread): transport, then recorder. Never raises."""
        try:
            with self._tx_lock:
                if self.closed:
                    return
                self.transport.write(data)
                self.tx_bytes += len(data)
                rec = self.hooks.on_tx
                if rec is not None:
                    _record(rec, self._tx_split, self.clock(), data)
        except Exception:  # noqa: BLE001 - never raise into MAVSDK
            pass

    def pump(self) -> bool:
        """Read what the transport has: to MAVSDK first, then the recorder (whole packets).
        True when bytes came. Never raises."""
        if self.closed:
            return False
        try:
            data = self.transport.read()
            if not data:
                return False
            self.drone.pass_received_raw_bytes(bytes(data))
            self.rx_bytes += len(data)
            rec = self.hooks.on_rx
            if rec is not None:
                _record(rec, self._rx_split, self.clock(), data)
            return True
        except Exception:  # noqa: BLE001
            if self.on_error is not None:
                self.on_error()
            return False

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                fd = self.transport.fileno()
                if fd is None:
                    self._stop.wait(0.01)  # e.g. a TCP peer went away: nothing to select on
                else:
                    select.select([fd], [], [], 0.05)
            except (OSError, ValueError):
                self._stop.wait(0.01)
            if not self._stop.is_set():
                self.pump()

    def tick(self) -> None:
        """Caller's thread, every poll / service: start the reader thread (lazily, so a recorder
        attached after construction sees the first packets) or read the transport here."""
        if self.closed:
            return
        if self.threaded:
            if self.thread is None:
                self.thread = threading.Thread(target=self._loop, name="mavsdk-link-rx", daemon=True)
                self.thread.start()
        else:
            self.pump()

    def stop_reading(self) -> None:
        self._stop.set()
        if self.thread is not None:
            self.thread.join(timeout=2.0)  # no pass_received_raw_bytes after MAVSDK is destroyed

    def close_tx(self) -> None:
        with self._tx_lock:
            self.closed = True  # MAVSDK's last sends go nowhere
