"""Traffic of a whole mission, real or emulated, as pymavlink decodes it: for the conformance
test (test_conformance.py). Every message the autopilot (system 1, component 1) sent, with
its time (s from the first message), grouped by type."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

Traffic = dict[str, list[tuple[float, object]]]


def read_tlog(path: Path) -> Traffic:
    """A .tlog read with mavutil (its own timestamps)."""
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    by: Traffic = defaultdict(list)
    t0 = None
    while True:
        m = conn.recv_match()
        if m is None:
            break
        if m.get_srcSystem() != 1 or m.get_srcComponent() != 1 or m.get_type() == "BAD_DATA":
            continue
        t0 = m._timestamp if t0 is None else t0
        by[m.get_type()].append((m._timestamp - t0, m))
    conn.close()
    return dict(by)


class Tap:
    """Wraps a SimVehicle: what advance() emits is decoded by pymavlink, stamped with sim time."""

    def __init__(self, sim):
        self.sim = sim
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.by: Traffic = defaultdict(list)

    def advance(self, dt_s: float) -> bytes:
        data = self.sim.advance(dt_s)
        for m in self.parser.parse_buffer(data) or []:
            if m.get_srcSystem() == 1 and m.get_srcComponent() == 1 and m.get_type() != "BAD_DATA":
                self.by[m.get_type()].append((self.sim.t_s, m))
        return data

    def __getattr__(self, name):
        return getattr(self.sim, name)
