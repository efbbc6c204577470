"""The baselines' setpoints are flown by the emulated autopilot's cascade on its own estimate,
the numbers its LOCAL_POSITION_NED streams to the laws, not on the true state: with the
position wander alone and with the recorded errors (position and velocity)."""

from __future__ import annotations

import math

import pytest

from sitl.position_control import estimated_state
from sitl.server import SimVehicle

pytestmark = pytest.mark.lockstep


@pytest.mark.parametrize("errors", ["position", "recorded"])
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_cascade_reads_what_local_position_ned_streams(autopilot, errors):
    # pos_wander_std_m widens the "position" wander; "recorded" has its own fitted process
    sim = SimVehicle(autopilot, seed=4, boot_position_delay_s=0.0, estimate_errors=errors,
                     pos_wander_std_m=(0.5, 0.2))
    sim.vehicle.body.set_state(vel_ned_m_s=(0.3, -0.2, 0.1))
    sim.advance(3.0)                                   # the estimate error has wandered off
    w, ev = sim.ap.wander, sim.ap.estimate.vel_ned_m_s
    pos, vel = estimated_state(sim.vehicle, w, ev)
    msg = sim.telemetry.local_position(sim._t_us)
    streamed = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
    assert pos == pytest.approx(streamed[0], abs=1e-5) and vel == pytest.approx(streamed[1], abs=1e-5)
    truth = sim.truth
    pos_off = math.dist(pos, truth.pos_ned_m)
    vel_off = math.dist(vel, truth.vel_ned_m_s)
    if errors == "position":
        assert pos_off > 0.05 and vel_off < 1e-9       # not the true position; the true velocity
    else:
        assert pos_off > 1e-3 and vel_off > 1e-3       # neither the true position nor velocity
