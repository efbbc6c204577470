"""ArduPilot DataFlash logs (.bin) as Observation streams (pymavlink DFReader; see
offboard/logs/sources.py)."""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from offboard.dialect import ap_mode_name
from offboard.errors import LogError
from offboard.frames import euler_to_quat
from offboard.logs.format import LogTruncated
from offboard.types import Observation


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
                    # ArduCopter's numbering (the multirotors this project flies): offboard/dialect.py
                    yield "tr", [m.TimeUS / 1e6, ap_mode_name(int(mode)), ap_mode_name(int(m.ModeNum)),
                                 f"reason {m.Rsn}"]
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
