"""PX4 ULog (.ulg) as Observation streams (pyulog; see offboard/logs/sources.py)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from offboard.errors import LogError
from offboard.types import Observation


# PX4 vehicle_status.nav_state (msg/VehicleStatus.msg), named as the HEARTBEAT's modes are
# (offboard/dialect.py px4_mode_name), so a .ulg and a .tlog of one flight read the same
NAV_STATES = {0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO.MISSION", 4: "AUTO.LOITER", 5: "AUTO.RTL",
              6: "POSITION_SLOW", 10: "ACRO", 12: "DESCEND", 13: "TERMINATION", 14: "OFFBOARD", 15: "STABILIZED",
              17: "AUTO.TAKEOFF", 18: "AUTO.LAND", 19: "AUTO.FOLLOW_TARGET", 20: "AUTO.PRECLAND", 21: "ORBIT",
              22: "AUTO.VTOL_TAKEOFF"}


def nav_state_name(nav: int) -> str:
    return NAV_STATES.get(nav, f"nav_state {nav}")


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
                out.append(("tr", [t, nav_state_name(prev_nav), nav_state_name(nav), "vehicle_status"]))
            if fs and not prev_fs:
                out.append(("fs", [t, "autopilot", nav_state_name(nav), "PX4 vehicle_status.failsafe set"]))
            prev_nav, prev_fs = nav, fs
        return out
