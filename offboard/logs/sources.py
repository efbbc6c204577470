"""Logs the project did not write, turned into Observation streams: MAVLink .tlog, PX4 .ulg,
ArduPilot DataFlash .bin. `open_log(path)` picks the reader from the file's content.

Every source has: kind, path, meta (incl. hover_thrust_norm when the log says), config (None),
size_bytes, position (bytes consumed, for progress), error (LogError or None: reading stopped
early, what precedes was yielded) and events() yielding (kind, payload):
  'o'  Observation (t_s on the autopilot's boot clock, s)
  'tr' [t_s, from_mode, to_mode, reason]   flight-mode changes
  'fs' [t_s, kind, action, message]        autopilot failsafes, where the log says
Observations are produced at the rate of the log's body-rate source, each with the latest
attitude, velocity, position and acceleration logged at or before it; none until attitude,
rates and velocity have all been seen. Units are converted to SI/radians, frames to NED/FRD.
"""

from __future__ import annotations

import atexit
import lzma
import shutil
import tempfile
from pathlib import Path

from offboard.errors import LogError

ULOG_MAGIC = b"ULog\x01\x12\x35"
DF_MAGIC = b"\xa3\x95"


# --------------------------------------------------------------------------------------
def sniff(path: Path) -> str:
    """'offboard', 'tlog', 'ulg' or 'bin' from the first bytes (extension as a tie-break)."""
    from offboard.logs.reader import is_own_log

    if is_own_log(path):
        return "offboard"
    try:
        with open(path, "rb") as f:
            head = f.read(16)
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc.strerror}", 0) from None
    if head.startswith(ULOG_MAGIC):
        return "ulg"
    if head.startswith(DF_MAGIC):
        return "bin"
    if len(head) >= 9 and head[8] in (0xFE, 0xFD):
        return "tlog"
    ext = path.suffix.lower()
    if ext in (".tlog", ".ulg", ".bin"):
        raise LogError(f"{path}: does not look like a {ext} file (first bytes {head[:8].hex()})", 0)
    raise LogError(f"{path}: unknown log format (not an offboard log folder, .tlog, .ulg or .bin)", 0)


def open_log(path: str | Path, tmpdir: str | Path | None = None):
    """Open any supported log. A .xz file is decompressed to a temporary file first."""
    p = _check_input(Path(path))
    if p.suffix == ".xz":
        tmp = Path(tempfile.mkdtemp(prefix="offboard-log-", dir=tmpdir))
        atexit.register(shutil.rmtree, tmp, True)
        out = tmp / p.stem
        try:
            with lzma.open(p) as src, open(out, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
        except (lzma.LZMAError, EOFError, OSError) as exc:
            raise LogError(f"{p}: cannot decompress: {exc}", 0) from None
        p = _check_input(out)
    kind = sniff(p)
    if kind == "offboard":
        from offboard.logs.reader import OwnLog

        return OwnLog(p)
    if kind == "tlog":
        from offboard.logs.tlog import TlogSource

        return TlogSource(p)
    if kind == "ulg":
        from offboard.logs.ulog import UlogSource

        return UlogSource(p)
    from offboard.logs.dataflash import BinSource

    return BinSource(p)


def _check_input(p: Path) -> Path:
    """The file to read for p, or a LogError a user understands: missing, a folder that holds
    no flight log, an empty file (a log whose writer never wrote)."""
    from offboard.logs.format import FLIGHT_FILE

    if not p.exists():
        raise LogError(f"{p}: no such file or folder", 0)
    if p.is_dir():
        inner = p / FLIGHT_FILE
        if not inner.is_file():
            logs = sorted(x.name for x in p.iterdir() if x.suffix in (".tlog", ".ulg", ".bin", ".xz")
                          or (x / FLIGHT_FILE).is_file())[:3]
            hint = f" (it holds {', '.join(logs)}: give one of them)" if logs else ""
            raise LogError(f"{p}: a folder without {FLIGHT_FILE}, so not an offboard flight log{hint}", 0)
        p = inner
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise LogError(f"cannot read {p}: {exc.strerror}", 0) from None
    if size == 0:
        raise LogError(f"{p}: file is empty (0 bytes): nothing was recorded", 0)
    return p

