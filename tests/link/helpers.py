"""The link against the SITL's own vehicle endpoint (sitl.server.SimVehicle: in memory, lockstep),
so the link is tested against the one description of each autopilot the project has."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from sitl.server import SimVehicle


class Tap:
    """A SimVehicle that also keeps every message it received (what the link sent), and may
    drop or rewrite bytes either way (`uplink` / `downlink`: bytes -> bytes)."""

    def __init__(self, sim: SimVehicle):
        self.sim = sim
        self.received: list = []
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.uplink = None
        self.downlink = None

    def receive(self, data: bytes) -> None:
        for m in self._parser.parse_buffer(data) or []:
            if m.get_msgId() >= 0:
                self.received.append(m)
        if self.uplink is not None:
            data = self.uplink(data)
        if data:
            self.sim.receive(data)

    def advance(self, dt_s: float) -> bytes:
        out = self.sim.advance(dt_s)
        return self.downlink(out) if self.downlink is not None else out

    @property
    def t_s(self) -> float:
        return self.sim.t_s

    def sent(self, mtype: str) -> list:
        return [m for m in self.received if m.get_type() == mtype]


def drop_messages(*names: str):
    """A `Tap.downlink` filter: the vehicle's own frames of these message types are removed
    (whole frames, the rest byte for byte), so a test's hand-built messages are the only ones
    of that type the link sees."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    drop = set(names)

    def f(data: bytes) -> bytes:
        return b"".join(bytes(m.get_msgbuf()) for m in parser.parse_buffer(data) or []
                        if m.get_type() not in drop)
    return f


def make(autopilot: str = "px4", link_kw: dict | None = None, **sim_kw):
    """(tap, transport, link) wired in memory; nothing has run yet."""
    tap = Tap(SimVehicle(autopilot, **sim_kw))
    tr = MemoryTransport(tap.receive)
    link = PymavlinkLink(tr, **(link_kw or {}))
    return tap, tr, link


def run(tap: Tap, tr: MemoryTransport, link, seconds: float, dt: float = 0.01, extra: bytes = b"") -> list:
    """Lockstep: step the vehicle by dt, hand its bytes to the link, poll and service."""
    obs = []
    for i in range(int(round(seconds / dt))):
        tr.feed(tap.advance(dt) + (extra if i == 0 else b""))
        obs += link.poll(tap.t_s)
        link.service(tap.t_s)
    return obs


def until(tap, tr, link, cond, max_s: float = 5.0, dt: float = 0.01) -> bool:
    """Run until cond() (checked each step) or max_s of sim time; True if it became true."""
    for _ in range(int(round(max_s / dt))):
        if cond():
            return True
        run(tap, tr, link, dt, dt)
    return cond()
