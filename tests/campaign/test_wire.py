"""The scenario's sensing chain in front of the product's link: the vehicle's bytes arrive
latency_s late, none inside a drop-out window (only once armed), the camera's pose is the one
of the same delayed instant, and what we send reaches the vehicle at once."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.harness.campaign_wire import DelayedVehicle

pytestmark = pytest.mark.unit


class Truth:
    def __init__(self, x):
        self.pos_ned_m = (x, 0.0, -2.0)
        self.q_wxyz = (1.0, 0.0, 0.0, 0.0)


class Clockwork:
    """A stand-in vehicle: emits its time as bytes at every advance, moves north at 1 m/s."""

    EMITS_WHOLE_PACKETS = True

    def __init__(self):
        self.t_s = 0.0
        self.got = []
        self.crashed = False
        self.mode_name = "OFFBOARD"

    @property
    def truth(self):
        return Truth(self.t_s)

    def advance(self, dt):
        self.t_s = round(self.t_s + dt, 9)
        return f"{self.t_s:.2f};".encode()

    def receive(self, data):
        self.got.append(data)


def _times(chunks):
    return [float(x) for c in chunks for x in c.decode().split(";") if x]


def test_bytes_arrive_latency_late_and_the_camera_sees_the_same_instant():
    inner = Clockwork()
    v = DelayedVehicle(inner, latency_s=0.03)
    out = [v.advance(0.01) for _ in range(10)]
    assert out[0] == out[1] == b""               # nothing has aged 30 ms yet
    assert _times(out) == pytest.approx([0.01 * k for k in range(1, 8)])   # emitted up to t = 0.07
    assert v.t_s == pytest.approx(0.10) and v.truth.pos_ned_m[0] == pytest.approx(0.10)
    assert v.seen_pose()[0][0] == pytest.approx(0.07)
    v.receive(b"sp")
    assert inner.got == [b"sp"]                 # the uplink is not delayed
    assert v.mode_name == "OFFBOARD" and not v.crashed


def test_no_latency_passes_bytes_through_and_dropouts_wait_until_armed():
    inner = Clockwork()
    v = DelayedVehicle(inner, dropout_per_s=20.0, dropout_len_s=0.05, seed=3)
    assert all(v.advance(0.01) for _ in range(20))        # not armed: nothing lost
    assert v.seen_pose()[0][0] == pytest.approx(v.t_s)
    v.dropouts_on = True
    got = [v.advance(0.01) for _ in range(200)]
    lost = sum(1 for b in got if not b)
    assert v.dropouts >= 5 and lost >= 4 * v.dropouts   # each window 50 ms of 10 ms ticks
    assert sum(1 for b in got if b) >= 50


def test_a_real_sitl_behind_the_wire_still_speaks_whole_mavlink():
    from sitl.server import SimVehicle

    v = DelayedVehicle(SimVehicle("px4", seed=1, boot_position_delay_s=0.0), latency_s=0.05)
    parser = mav.MAVLink(None)
    data = b"".join(v.advance(0.02) for _ in range(100))
    msgs = parser.parse_buffer(data) or []
    assert {m.get_type() for m in msgs} >= {"HEARTBEAT"} and parser.total_receive_errors == 0
