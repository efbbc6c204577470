"""A tiny lockstep MAVLink client for the SITL tests (real MAVLink v2 bytes, no sockets)."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.server import SimVehicle


class Client:
    def __init__(self, sim: SimVehicle):
        self.sim = sim
        self.enc = mav.MAVLink(None, 255, 190)
        self.dec = mav.MAVLink(None, 0, 0)
        self.dec.robust_parsing = True
        self.msgs: list = []

    def run(self, dt: float) -> list:
        got = [m for m in (self.dec.parse_buffer(self.sim.advance(dt)) or []) if m.get_type() != "BAD_DATA"]
        self.msgs.extend(got)
        return got

    def send(self, msg) -> None:
        self.sim.receive(msg.pack(self.enc))

    def cmd(self, command: int, *p: float) -> int | None:
        """Send COMMAND_LONG, return the COMMAND_ACK result (None if no ACK within 50 ms)."""
        pp = list(p) + [0.0] * (7 - len(p))
        self.send(mav.MAVLink_command_long_message(1, 1, command, 0, *pp))
        for m in self.run(0.05):
            if m.get_type() == "COMMAND_ACK" and m.command == command:
                return m.result
        return None

    def sp(self, rates=(0.0, 0.0, 0.0), thrust: float = 0.5, mask: int = 128, q=(1.0, 0.0, 0.0, 0.0)) -> None:
        self.send(mav.MAVLink_set_attitude_target_message(0, 1, 1, mask, list(q), *rates, thrust))

    def stream(self, secs: float, rates=(0.0, 0.0, 0.0), thrust: float = 0.5, mask: int = 128, hz: float = 50.0) -> None:
        n = int(round(secs * hz))
        for _ in range(n):
            self.sp(rates, thrust, mask)
            self.run(1.0 / hz)

    def last(self, mtype: str):
        for m in reversed(self.msgs):
            if m.get_type() == mtype:
                return m
        return None


def px4_airborne(seed: int = 0, **kw) -> tuple[SimVehicle, Client]:
    """A PX4 flavour hovering at MIS_TAKEOFF_ALT in AUTO.LOITER."""
    sim = SimVehicle("px4", seed=seed, **kw)
    c = Client(sim)
    c.run(0.5)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4, 3) == 0
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert c.cmd(mav.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7)) == 0
    c.run(5.0)
    assert sim.mode_name == "AUTO.LOITER"
    return sim, c


def ap_airborne(seed: int = 0, alt: float = 2.5, **kw) -> tuple[SimVehicle, Client]:
    """An ArduPilot flavour hovering at alt in GUIDED (booted with its position at once)."""
    kw.setdefault("boot_position_delay_s", 0.0)
    sim = SimVehicle("ardupilot", seed=seed, **kw)
    c = Client(sim)
    c.run(0.5)
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4) == 0
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
    assert c.cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) == 0
    c.run(5.0)
    return sim, c


def height(sim: SimVehicle) -> float:
    return sim.vehicle.ground_d_m - sim.truth.pos_ned_m[2]
