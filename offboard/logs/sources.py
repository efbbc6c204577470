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
import contextlib
import lzma
import math
import os
import shutil
import struct
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from offboard.errors import LogError
from offboard.logs.format import LogTruncated
from offboard.frames import euler_to_quat
from offboard.types import Observation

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
    p = Path(path)
    if not p.exists():
        raise LogError(f"{p}: no such file or folder", 0)
    if p.suffix == ".xz":
        tmp = Path(tempfile.mkdtemp(prefix="offboard-log-", dir=tmpdir))
        atexit.register(shutil.rmtree, tmp, True)
        out = tmp / p.stem
        try:
            with lzma.open(p) as src, open(out, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
        except (lzma.LZMAError, EOFError, OSError) as exc:
            raise LogError(f"{p}: cannot decompress: {exc}", 0) from None
        p = out
    kind = sniff(p)
    if kind == "offboard":
        from offboard.logs.reader import OwnLog

        return OwnLog(p)
    return {"tlog": TlogSource, "ulg": UlogSource, "bin": BinSource}[kind](p)


# --------------------------------------------------------------------------------------
class TlogSource:
    """A MAVLink telemetry log: [8-byte big-endian us timestamp][packet] repeated.

    Attitude: ATTITUDE_QUATERNION (or ATTITUDE); rates from the same message; velocity and
    position: LOCAL_POSITION_NED; specific force: HIGHRES_IMU. Only the first system that
    sends attitude is used (our own outgoing packets carry another system id). Observation
    time is time_boot_ms (1 ms resolution); one observation per attitude message with a new
    time. Framing is checked packet by packet; a bad start byte or CRC stops reading there.
    """

    kind = "tlog"
    config = None

    def __init__(self, path: Path):
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        self.path = Path(path)
        try:
            self._data = self.path.read_bytes()
        except OSError as exc:
            raise LogError(f"cannot read {self.path}: {exc.strerror}", 0) from None
        self.size_bytes = len(self._data)
        self.position = 0
        self.error: LogError | None = None
        self.meta: dict[str, Any] = {"source": "tlog"}
        self._mav = mavlink.MAVLink(None)
        self._mav.robust_parsing = False
        self._mavlink = mavlink
        self.packets = 0
        self.setpoints: list = []  # SET_ATTITUDE_TARGET seen (t_wall_s, rates, thrust)

    def events(self) -> Iterator[tuple[str, Any]]:
        # The six message types needed are unpacked here with pymavlink's own struct layouts
        # and CRC extras rather than through MAVLink.decode, which builds a message object
        # per packet and was half of the replay time.
        from pymavlink.dialects.v20.ardupilotmega import mavlink_map, x25crc

        data = self._data
        n = len(data)
        pos = 0
        want = {0, 30, 31, 32, 105, 82}
        layouts = {i: (mavlink_map[i].unpacker, mavlink_map[i].crc_extra) for i in want}
        unpack_ts = struct.Struct(">Q").unpack_from
        vehicle = None
        q = rate = vel = pos_ned = acc = None
        last_t = None
        mode = None
        while pos < n:
            if n - pos < 10:
                self.error = LogTruncated(f"{self.path}: truncated at byte {pos}: {n - pos} bytes left, too few for a packet; "
                                      f"{self.packets} packets before it were read", pos)
                return
            magic = data[pos + 8]
            plen = data[pos + 9]
            if magic == 0xFD:
                size = plen + 12 + (13 if data[pos + 10] & 1 else 0)
                hdr = 10
            elif magic == 0xFE:
                size = plen + 8
                hdr = 6
            else:
                self.error = LogError(f"{self.path}: corrupt at byte {pos + 8}: 0x{magic:02x} is not a MAVLink start byte "
                                      f"(0xFE/0xFD); {self.packets} packets before it were read", pos + 8)
                return
            end = pos + 8 + size
            if end > n:
                self.error = LogTruncated(f"{self.path}: truncated at byte {pos}: packet needs {size} bytes, "
                                      f"{n - pos - 8} left; {self.packets} packets before it were read", pos)
                return
            if magic == 0xFD:
                msgid = data[pos + 15] | (data[pos + 16] << 8) | (data[pos + 17] << 16)
                sysid = data[pos + 13]
            else:
                msgid = data[pos + 13]
                sysid = data[pos + 11]
            if msgid in want:
                unpacker, crc_extra = layouts[msgid]
                p0 = pos + 8 + hdr
                crc = x25crc(data[pos + 9:p0 + plen])
                crc.accumulate(bytes((crc_extra,)))
                if crc.crc != data[p0 + plen] | (data[p0 + plen + 1] << 8):
                    self.error = LogError(f"{self.path}: corrupt packet at byte {pos + 8}: invalid MAVLink CRC "
                                          f"(message id {msgid}); {self.packets} packets before it were read", pos + 8)
                    return
                payload = data[p0:p0 + plen]
                if plen < unpacker.size:  # MAVLink 2 trims trailing zeros
                    payload = payload + bytes(unpacker.size - plen)
                try:
                    m = unpacker.unpack(payload[:unpacker.size])
                except struct.error as exc:
                    self.error = LogError(f"{self.path}: corrupt packet at byte {pos + 8}: {exc}; "
                                          f"{self.packets} packets before it were read", pos + 8)
                    return
                if msgid == 82:  # SET_ATTITUDE_TARGET: our own setpoints, for comparison/plots
                    self.setpoints.append((unpack_ts(data, pos)[0] * 1e-6, (m[5], m[6], m[7]), m[8]))
                elif msgid == 0:
                    # custom_mode, type, autopilot, base_mode, ...
                    if sysid == vehicle and m[2] != 8:  # MAV_AUTOPILOT_INVALID: a GCS
                        new = (m[3] & 128 != 0, m[0])
                        if new != mode:
                            if mode is not None and last_t is not None:
                                yield "tr", [last_t, _mode_name(mode), _mode_name(new), "heartbeat"]
                            mode = new
                elif vehicle is None and msgid in (30, 31):
                    vehicle = sysid
                if sysid == vehicle:
                    if msgid == 31:
                        q = (m[1], m[2], m[3], m[4])
                        rate = (m[5], m[6], m[7])
                    elif msgid == 30:
                        if q is None or self._att_only:
                            self._att_only = True
                            q = euler_to_quat(m[1], m[2], m[3])
                        rate = (m[4], m[5], m[6])
                    elif msgid == 32:
                        vel = (m[4], m[5], m[6])
                        pos_ned = (m[1], m[2], m[3])
                    elif msgid == 105:
                        acc = (m[1], m[2], m[3])
                    if msgid in (30, 31) and vel is not None and q is not None:
                        t = m[0] / 1000.0
                        if last_t is None or t > last_t:
                            last_t = t
                            yield "o", Observation(t, q, rate, vel, None, pos_ned, acc)
            self.packets += 1
            pos = end
            self.position = pos

    _att_only = False


def _mode_name(mode: tuple[bool, int]) -> str:
    armed, custom = mode
    return f"{'armed' if armed else 'disarmed'}/mode {custom}"


# --------------------------------------------------------------------------------------
def _latest_index(t_src, t_clock):
    """For each clock time, index of the latest source sample at or before it (-1: none)."""
    import numpy as np

    return np.searchsorted(t_src, t_clock, side="right") - 1


class UlogSource:
    """A PX4 ULog (pyulog). Clock: vehicle_angular_velocity (rad/s FRD). Attitude:
    vehicle_attitude q (w,x,y,z, FRD->NED); velocity and position: vehicle_local_position
    (vx..vz, x..z, NED); specific force: vehicle_acceleration (FRD). Timestamps: the
    `timestamp` field (us since boot). Modes: vehicle_status.nav_state; failsafes:
    vehicle_status.failsafe. Hover thrust: parameter MPC_THR_HOVER."""

    kind = "ulg"
    config = None
    TOPICS = ["vehicle_attitude", "vehicle_angular_velocity", "vehicle_local_position",
              "vehicle_acceleration", "vehicle_status"]

    def __init__(self, path: Path):
        from pyulog import ULog

        self.path = Path(path)
        self.size_bytes = self.path.stat().st_size
        self.position = 0
        self.error: LogError | None = None
        try:
            self.ulog = ULog(str(self.path), self.TOPICS)
        except Exception as exc:  # noqa: BLE001 - pyulog raises assorted types on bad files
            raise LogError(f"{self.path}: cannot parse ULog: {type(exc).__name__}: {exc}", 0) from None
        self.meta: dict[str, Any] = {"source": "ulg"}
        hover = self.ulog.initial_parameters.get("MPC_THR_HOVER")
        if hover is not None and 0.0 < hover < 1.0:
            self.meta["hover_thrust_norm"] = float(hover)
        if getattr(self.ulog, "file_corruption", False):
            self.error = LogError(f"{self.path}: pyulog reports corruption; the data read before it is used", None)

    def _topic(self, name: str):
        for d in self.ulog.data_list:
            if d.name == name and d.multi_id == 0:
                return d.data
        return None

    def events(self) -> Iterator[tuple[str, Any]]:
        import numpy as np

        att, rates, lpos = (self._topic(n) for n in self.TOPICS[:3])
        missing = [n for n, d in zip(self.TOPICS[:3], (att, rates, lpos)) if d is None or len(d["timestamp"]) == 0]
        if missing:
            raise LogError(f"{self.path}: ULog has no {', '.join(missing)}: cannot build observations", None)
        acc = self._topic("vehicle_acceleration")
        t = rates["timestamp"].astype(np.int64)
        ia = _latest_index(att["timestamp"], t)
        il = _latest_index(lpos["timestamp"], t)
        ix = _latest_index(acc["timestamp"], t) if acc is not None else None
        ok = (ia >= 0) & (il >= 0)
        cols = lambda d, names: np.column_stack([d[k].astype(float) for k in names]).tolist()  # noqa: E731
        Q = cols(att, ["q[0]", "q[1]", "q[2]", "q[3]"])
        W = cols(rates, ["xyz[0]", "xyz[1]", "xyz[2]"])
        V = cols(lpos, ["vx", "vy", "vz"])
        P = cols(lpos, ["x", "y", "z"])
        A = cols(acc, ["xyz[0]", "xyz[1]", "xyz[2]"]) if acc is not None else None
        ts = (t / 1e6).tolist()
        events = self._status_events()
        ev_i = 0
        n = len(ts)
        for k in range(n):
            while ev_i < len(events) and events[ev_i][1][0] <= ts[k]:
                yield events[ev_i]
                ev_i += 1
            if not ok[k]:
                continue
            self.position = int(self.size_bytes * (k + 1) / n)
            a = A[ix[k]] if A is not None and ix[k] >= 0 else None
            yield "o", Observation(ts[k], tuple(Q[ia[k]]), tuple(W[k]), tuple(V[il[k]]), None, tuple(P[il[k]]),
                                   tuple(a) if a is not None else None)
        yield from events[ev_i:]

    def _status_events(self) -> list:
        st = self._topic("vehicle_status")
        out: list = []
        if st is None:
            return out
        prev_nav = prev_fs = None
        for i, ts in enumerate(st["timestamp"]):
            t = float(ts) / 1e6
            nav = int(st["nav_state"][i])
            fs = int(st["failsafe"][i]) if "failsafe" in st else 0
            if prev_nav is not None and nav != prev_nav:
                out.append(("tr", [t, f"nav_state {prev_nav}", f"nav_state {nav}", "vehicle_status"]))
            if fs and not prev_fs:
                out.append(("fs", [t, "autopilot", f"nav_state {nav}", "PX4 vehicle_status.failsafe set"]))
            prev_nav, prev_fs = nav, fs
        return out


# --------------------------------------------------------------------------------------
@contextlib.contextmanager
def _quiet_stderr():
    """Silence file descriptor 2 (pymavlink's indexer prints from C and Python alike)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


class BinSource:
    """An ArduPilot DataFlash log (pymavlink DFReader). Clock: IMU instance 0 (GyrX..Z rad/s,
    AccX..Z m/s^2, FRD), falling back to RATE (R, P, Y in deg/s) when there is no IMU.
    Attitude: XKQ core 0 (Q1..Q4 = w,x,y,z), else ATT (Roll, Pitch, Yaw in deg). Velocity and
    position: XKF1 core 0 (VN, VE, VD m/s; PN, PE, PD m, NED). TimeUS: us since boot. Modes:
    MODE; failsafes: ERR. Hover thrust: parameter MOT_THST_HOVER."""

    kind = "bin"
    config = None
    TYPES = ["XKQ", "ATT", "XKF1", "IMU", "RATE", "MODE", "ERR", "PARM"]

    def __init__(self, path: Path):
        from pymavlink import DFReader

        self.path = Path(path)
        self.size_bytes = self.path.stat().st_size
        self.position = 0
        self.error: LogError | None = None
        self.meta: dict[str, Any] = {"source": "bin"}
        try:
            with _quiet_stderr():  # DFReader prints a line per bad byte; we report the first
                self._r = DFReader.DFReader_binary(str(self.path), zero_time_base=False)
        except Exception as exc:  # noqa: BLE001 - DFReader raises assorted types on bad files
            raise LogError(f"{self.path}: cannot parse DataFlash log: {type(exc).__name__}: {exc}", 0) from None
        self.first_bad = self._first_gap()

    def _first_gap(self) -> int | None:
        """Byte offset of the first damage: where a record should start (right after the one
        before) but none does. DFReader skips such bytes and resyncs; we stop there instead."""
        import numpy as np

        r = self._r
        starts, ends = [], []
        for mtype, offs in enumerate(r.offsets):
            if offs and mtype in r.formats:
                a = np.asarray(offs, dtype=np.int64)
                starts.append(a)
                ends.append(a + r.formats[mtype].len)
        if not starts:
            self.good_end = 0
            return 0
        st, en = np.concatenate(starts), np.concatenate(ends)
        order = np.argsort(st, kind="stable")
        st, en = st[order], en[order]
        if st[0] != 0:
            return 0
        # where good data ends: a last record cut short, or trailing bytes that start none
        self.good_end = int(st[-1]) if en[-1] > r.data_len else int(en[-1])
        bad = np.nonzero(st[1:] != en[:-1])[0]
        return int(en[bad[0]]) if len(bad) else None

    def events(self) -> Iterator[tuple[str, Any]]:
        r = self._r
        q = vel = pos = None
        rate_deg = None
        have_imu = "IMU" in r.name_to_id
        mode = None
        d2r = math.pi / 180.0
        bad = self.first_bad
        while True:
            try:
                m = r.recv_match(type=self.TYPES)
            except Exception as exc:  # noqa: BLE001
                self.error = LogError(f"{self.path}: corrupt near byte {r.offset}: {type(exc).__name__}: {exc}", r.offset)
                return
            if m is None:
                break
            if bad is not None and r.offset > bad:
                self.error = LogError(f"{self.path}: corrupt at byte {bad}: no DataFlash record starts there "
                                      f"(bad header); reading stopped, the records before it were used", bad)
                return
            self.position = r.offset
            typ = m.get_type()
            if typ == "XKQ":
                if m.C == 0:
                    q = (m.Q1, m.Q2, m.Q3, m.Q4)
            elif typ == "XKF1":
                if m.C == 0:
                    vel = (m.VN, m.VE, m.VD)
                    pos = (m.PN, m.PE, m.PD)
            elif typ == "ATT":
                if "XKQ" not in r.name_to_id:
                    q = euler_to_quat(m.Roll * d2r, m.Pitch * d2r, m.Yaw * d2r)
            elif typ == "IMU":
                if m.I == 0 and q is not None and vel is not None:
                    yield "o", Observation(m.TimeUS / 1e6, q, (m.GyrX, m.GyrY, m.GyrZ), vel, None, pos,
                                           (m.AccX, m.AccY, m.AccZ))
            elif typ == "RATE":
                rate_deg = (m.R, m.P, m.Y)
                if not have_imu and q is not None and vel is not None:
                    yield "o", Observation(m.TimeUS / 1e6, q, (rate_deg[0] * d2r, rate_deg[1] * d2r, rate_deg[2] * d2r),
                                           vel, None, pos, None)
            elif typ == "MODE":
                if mode is not None and m.ModeNum != mode:
                    yield "tr", [m.TimeUS / 1e6, f"mode {mode}", f"mode {m.ModeNum}", f"reason {m.Rsn}"]
                mode = m.ModeNum
            elif typ == "ERR":
                yield "fs", [m.TimeUS / 1e6, f"subsys {m.Subsys}", f"ecode {m.ECode}", "ArduPilot ERR record"]
            elif typ == "PARM":
                if m.Name == "MOT_THST_HOVER" and 0.0 < m.Value < 1.0:
                    self.meta["hover_thrust_norm"] = float(m.Value)
        end = getattr(self, "good_end", self.size_bytes)
        if end < self.size_bytes:
            self.error = LogTruncated(f"{self.path}: truncated at byte {end}: the last {self.size_bytes - end} "
                                      f"bytes are an incomplete record (ignored)", end)
