"""The baselines' setpoints are flown by the emulated autopilot's cascade on its own estimate,
the numbers its LOCAL_POSITION_NED streams to the laws, not on the true state."""

from __future__ import annotations

import pytest

from sitl.position_control import estimated_state
from sitl.server import SimVehicle

pytestmark = pytest.mark.lockstep


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_cascade_reads_what_local_position_ned_streams(autopilot):
    sim = SimVehicle(autopilot, seed=4, boot_position_delay_s=0.0, pos_wander_std_m=(0.5, 0.2))
    sim.vehicle.body.set_state(vel_ned_m_s=(0.3, -0.2, 0.1))
    sim.advance(3.0)                                   # the estimate error has wandered off
    w = sim.ap.wander
    assert max(abs(c) for c in w) > 0.05
    pos, vel = estimated_state(sim.vehicle, w)
    msg = sim.telemetry.local_position(sim._t_us)
    streamed = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
    assert pos == pytest.approx(streamed[0], abs=1e-5) and vel == pytest.approx(streamed[1], abs=1e-5)
    truth = sim.truth.pos_ned_m
    assert max(abs(a - b) for a, b in zip(pos, truth)) > 0.05          # not the true position
