"""FlightRecorder: writes one flight's log folder as the flight goes.

Per-tick methods never raise: a write failure (disk full, folder removed) is reported once on
stderr and recording stops, the flight goes on. Each record is one line written and flushed
straight away, so a crash or Ctrl-C leaves every record but possibly the last one.
"""

from __future__ import annotations

import datetime as _dt
import os
import struct
import sys
import threading
import time
from pathlib import Path
from typing import Any

from offboard.errors import LogError
from offboard.logs import format as fmt
from offboard.types import Command, ControllerStatus, Observation

_TS = struct.Struct(">Q")  # tlog: big-endian microseconds since the Unix epoch before each packet


def new_log_dir(base: str | Path = "flight-logs", label: str = "flight", now: float | None = None) -> Path:
    """A fresh dated folder: base/YYYY-MM-DD/HHMMSS-label (suffixed -2, -3... if taken).

    The folder is created here (mkdir without exist_ok), so two runs started in the same second,
    even in two processes, never get the same one; FlightRecorder writes into it."""
    t = _dt.datetime.fromtimestamp(time.time() if now is None else now)
    parent = Path(base) / t.strftime("%Y-%m-%d")
    stem = f"{t.strftime('%H%M%S')}-{label}"
    p, n = parent / stem, 2
    while True:
        try:
            p.mkdir(parents=True, exist_ok=False)
            return p
        except FileExistsError:
            p, n = parent / f"{stem}-{n}", n + 1
        except OSError as exc:
            raise LogError(f"cannot create a log folder under {parent}: {exc.strerror}") from None


class FlightRecorder:
    """Record one flight into `path_dir` (created): flight.jsonl and mavlink.tlog.

    config: the resolved offboard Config (or its to_dict()). meta: anything JSON-able that
    describes the run (command line, autopilot, vehicle, target_ned_m, ...).
    flush_every: records between flushes; 1 (default) makes every record crash-safe.
    """

    def __init__(self, path_dir: str | Path, config: Any, meta: dict | None = None, flush_every: int = 1):
        self.path = Path(path_dir)
        flight = self.path / fmt.FLIGHT_FILE
        if flight.exists():
            raise LogError(f"{flight} already exists: choose another log folder (refusing to overwrite)")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._f = open(flight, "w", encoding="utf-8", buffering=1 << 16)
            self._tlog = open(self.path / fmt.TLOG_FILE, "wb", buffering=1 << 16)
        except OSError as exc:
            raise LogError(f"cannot create flight log in {self.path}: {exc.strerror}") from None
        cfg = config.to_dict() if hasattr(config, "to_dict") else dict(config)
        self._flush_every = max(1, int(flush_every))
        self._pending = 0
        self._lock = threading.Lock()  # the tlog may be fed from a link thread
        self._clock0: float | None = None  # first packet: caller clock and Unix time
        self._unix0 = 0.0
        self.closed = False
        self.failed: str | None = None
        self.records = 0
        self.packets = 0
        self._write(fmt.encode_other("hdr", {"format": fmt.FORMAT_NAME, "version": fmt.FORMAT_VERSION,
                                             "config": cfg, "meta": dict(meta or {}),
                                             "wall_time_s": time.time()}), force=True)

    # ---- internals -----------------------------------------------------------------------
    def _write(self, line: str, force: bool = False) -> None:
        if self.closed or self.failed:
            return
        try:
            self._f.write(line)
            self.records += 1
            self._pending += 1
            if force or self._pending >= self._flush_every:
                self._f.flush()
                self._pending = 0
        except (OSError, ValueError) as exc:
            self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        self.failed = f"{type(exc).__name__}: {exc}"
        print(f"offboard: flight log {self.path} stopped recording: {self.failed}", file=sys.stderr)

    def _record(self, encode, value: Any, what: str) -> None:
        try:
            line = encode(value)
        except (TypeError, IndexError, AttributeError) as exc:  # malformed input: note it, go on
            line = fmt.encode_other("bad", what, repr(exc))
        self._write(line)

    # ---- the API the runtime calls ---------------------------------------------------------
    def mavlink_in(self, t_wall_s: float, raw: bytes) -> None:
        """One MAVLink packet received (t_wall_s: any monotonic clock in s; the .tlog stamps
        it as Unix time anchored at the first packet)."""
        if self.closed or self.failed:
            return
        try:
            # a .tlog stamps Unix microseconds; the links pass their own clock (sim time in
            # lockstep, monotonic in real time), so anchor it to Unix time at the first packet
            with self._lock:
                if self._clock0 is None:
                    self._clock0, self._unix0 = t_wall_s, time.time()
                data = _TS.pack(int((self._unix0 + (t_wall_s - self._clock0)) * 1e6)) + bytes(raw)
                self._tlog.write(data)
                self.packets += 1
                if self._flush_every == 1:
                    self._tlog.flush()
        except (OSError, ValueError, struct.error) as exc:
            self._fail(exc)

    mavlink_out = mavlink_in  # a packet sent: the same .tlog, on the same clock

    def observation(self, obs: Observation) -> None:
        """An observation as the controller saw it (telemetry and image features)."""
        self._record(fmt.encode_observation, obs, "observation")

    def status(self, status: ControllerStatus) -> None:
        """The ControllerStatus of a step (deltas, L, u, udot, ...)."""
        self._record(fmt.encode_status, status, "status")

    def command(self, cmd: Command) -> None:
        """The command produced by the controller for the observation just recorded."""
        self._record(fmt.encode_command, cmd, "command")

    def controller_reset(self, obs_t_s: float | None, hover_thrust_norm: float | None,
                         thrust_n: float | None = None) -> None:
        """Controller.reset(obs, thrust_n) happened; obs_t_s is obs.t_s (None for reset(None)),
        hover_thrust_norm the seed the Controller was constructed with. Lets replay reset at
        exactly the same point."""
        self._write(fmt.encode_other("r", obs_t_s, hover_thrust_norm, thrust_n))

    def hover_seed(self, t_s: float, hover_thrust_norm: float) -> None:
        """Controller.set_hover_seed(hover_thrust_norm) happened (e.g. MPC_THR_HOVER read)."""
        self._write(fmt.encode_other("hs", t_s, hover_thrust_norm))

    def event(self, kind: str, t_s: float | None, t_host_s: float | None, *fields: Any,
              t_servo_s: float | None = None) -> None:
        """A transition ('tr': from, to, reason), a failsafe ('fs': kind, action, message) or an
        injected fault starting or ending ('fi': label 'target-loss@3:1', 'start' | 'end'),
        written and flushed as it happens. t_s: vehicle time of the newest sample (None before
        any); t_host_s: the runner's clock; t_servo_s: s since engagement (failsafes)."""
        f = [str(x) for x in fields]
        if kind == "tr":
            self._write(fmt.encode_other("tr", t_s, *f[:3], t_host_s), force=True)
        elif kind == "fs":
            self._write(fmt.encode_other("fs", t_s, *f[:3], t_host_s, t_servo_s), force=True)
        elif kind == "fi":
            self._write(fmt.encode_other("fi", t_s, *f[:2], t_host_s, t_servo_s), force=True)
        else:
            self._write(fmt.encode_other("bad", "event", str(kind)), force=True)

    def close(self, summary: dict | None = None) -> None:
        """Write the end record and close both files. Safe to call twice."""
        if self.closed:
            return
        self._write(fmt.encode_other("end", {"summary": dict(summary or {}), "wall_time_s": time.time()}), force=True)
        self.closed = True
        for f in (self._f, self._tlog):
            try:
                f.flush()
                os.fsync(f.fileno())
            except (OSError, ValueError):
                pass
            try:
                f.close()
            except OSError:
                pass

    def __enter__(self) -> "FlightRecorder":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close({"exit": "exception" if exc_type else "ok", **({"error": repr(exc)} if exc else {})})
