"""Read the project's own flight logs (flight.jsonl, see format.py).

`OwnLog(path)` opens a log folder (or its flight.jsonl) and reads the header; `events()`
yields (kind, payload) in file order. Reading stops at the first truncated or corrupt line:
what precedes it has been yielded, and `error` then holds a LogError naming the byte offset.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from offboard.errors import LogError
from offboard.logs import format as fmt

# kinds decoded into value types; the others are yielded as their raw list minus the kind
_DECODE = {"o": fmt.decode_observation, "s": fmt.decode_status, "c": fmt.decode_command}


def flight_file(path: str | Path) -> Path:
    """The flight.jsonl of a log folder (or the file itself)."""
    p = Path(path)
    return p / fmt.FLIGHT_FILE if p.is_dir() else p


def is_own_log(path: str | Path) -> bool:
    """True for a log folder holding flight.jsonl, or a file whose first line is our header."""
    p = flight_file(path)
    try:
        with open(p, "rb") as f:
            head = f.read(64)
    except OSError:
        return False
    return head.startswith(b'["hdr",')


class OwnLog:
    """One of our logs, opened for reading. Attributes: path, header, config (dict), meta."""

    kind = "offboard"

    def __init__(self, path: str | Path):
        self.path = flight_file(path)
        self._data = fmt.read_log_bytes(self.path)
        self.size_bytes = len(self._data)
        self.error: LogError | None = None
        self.position = 0  # bytes consumed so far (progress)
        end = self._data.find(b"\n")
        first = self._data[: end if end >= 0 else len(self._data)]
        try:
            rec = json.loads(first)
            ok = isinstance(rec, list) and len(rec) == 2 and rec[0] == "hdr" and isinstance(rec[1], dict)
        except ValueError:
            ok = False
        if not ok or end < 0:
            raise LogError(f"{self.path}: not an offboard flight log (no header line at byte 0)", 0)
        self.header: dict[str, Any] = rec[1]
        if self.header.get("format") != fmt.FORMAT_NAME:
            raise LogError(f"{self.path}: header names format {self.header.get('format')!r}, expected {fmt.FORMAT_NAME!r}", 0)
        if self.header.get("version", 0) > fmt.FORMAT_VERSION:
            raise LogError(f"{self.path}: log format version {self.header.get('version')} is newer than this reader "
                           f"({fmt.FORMAT_VERSION}): upgrade offboard", 0)
        self.config: dict | None = self.header.get("config")
        self.meta: dict = dict(self.header.get("meta") or {})
        self._body_start = end + 1
        self.summary: dict | None = None

    def events(self) -> Iterator[tuple[str, Any]]:
        """(kind, payload): 'o' Observation, 's' ControllerStatus, 'c' Command, others the
        record's fields as a list. Stops at damage (see `error`)."""
        data = self._data
        pos = self._body_start
        n = len(data)
        raw = json.JSONDecoder().raw_decode
        if data.isascii():  # then str offsets are byte offsets, and str parsing is faster
            data = data.decode("ascii")

            def loads(s: str):
                obj, end = raw(s)
                if end != len(s):  # raw_decode stops after one value: garbage may follow
                    raise ValueError(f"unexpected data after the record at column {end}")
                return obj
            nl = "\n"
        else:
            loads = json.loads
            nl = b"\n"
        decode = _DECODE
        lens = fmt.RECORD_LENS
        line_no = 1
        while pos < n:
            end = data.find(nl, pos)
            line_no += 1
            if end < 0:
                self.error = fmt.LogTruncated(f"{self.path}: truncated at byte {pos} (line {line_no}): the last record is "
                                      f"incomplete ({n - pos} bytes, no newline); the {line_no - 2} records before it were read", pos)
                return
            try:
                rec = loads(data[pos:end])
                kind = rec[0]
                if len(rec) not in lens[kind]:
                    raise ValueError(f"record {kind!r} has {len(rec)} fields, expected {lens[kind][0]}")
                fn = decode.get(kind)
                payload = fn(rec) if fn is not None else rec[1:]
            except (ValueError, TypeError, KeyError, IndexError) as exc:
                if isinstance(exc, KeyError):
                    why = f"unknown record kind {exc}"
                else:
                    why = str(exc) or type(exc).__name__
                self.error = LogError(f"{self.path}: corrupt record at byte {pos} (line {line_no}): {why}; "
                                      f"reading stopped, the {line_no - 2} records before it were read", pos)
                return
            pos = end + 1
            self.position = pos
            if kind == "end":
                self.summary = payload[0].get("summary") if isinstance(payload[0], dict) else None
            yield kind, payload
