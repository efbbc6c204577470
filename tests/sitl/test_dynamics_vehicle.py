"""Vehicle.step (sitl/vehicle.py) and the lockstep stepping of SimVehicle.advance against closed
forms: drag towards the wind and terminal velocity, the thrust curve, resting on the ground,
the setpoint delay on the vehicle clock, and advance's event schedule."""

from __future__ import annotations

import math

import pytest

from sitl.flavours import FLAVOURS
from sitl.vehicle import PHYSICS_DT_S, Vehicle, VehicleParams
from tests.sitl.helpers import px4_airborne


def _airborne(vp: VehicleParams, height_m: float = 1000.0, **kw) -> Vehicle:
    v = Vehicle(vp, seed=0, pos_ned_m=(0.0, 0.0, 0.0), **kw)
    v.body.set_state(pos_ned_m=(0.0, 0.0, -height_m))
    v.on_ground = False
    return v


def _steps(v: Vehicle, t_s: float) -> None:
    for _ in range(int(round(t_s / PHYSICS_DT_S))):
        v.step()


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_motors_off_falls_towards_the_wind_and_terminal_velocity(flavour: str):
    wind = (3.0, -1.0, 0.5)
    vp = FLAVOURS[flavour].vehicle.with_overrides(wind_ned_m_s=wind)
    v = _airborne(vp)
    m, c, g = vp.body.mass_kg, vp.drag_n_per_m_s, vp.body.gravity_m_s2
    t = 3.0
    _steps(v, t)
    # m v' = m g e3 - c (v - wind): each axis approaches its limit with time constant m / c
    lim = (wind[0], wind[1], wind[2] + m * g / c)
    decay = 1.0 - math.exp(-c / m * t)
    for got, end in zip(v.body.vel_ned_m_s, lim):
        assert got == pytest.approx(end * decay, rel=1e-3)
    assert v.t_s == pytest.approx(t, abs=1e-9) and not v.crashed


@pytest.mark.parametrize("hover_error", [0.0, 0.2, -0.15])
def test_thrust_curve_sets_the_vertical_acceleration(hover_error: float):
    """Thrust m g (x / h_true)^p at the nominal hover throttle x: level, no drag, a constant
    vertical acceleration g (1 - (x / h_true)^p)."""
    vp = FLAVOURS["px4"].vehicle.with_overrides(drag_n_per_m_s=0.0, setpoint_delay_s=0.0)
    v = _airborne(vp, hover_error=hover_error)
    x = vp.hover_throttle
    v.motors_on = True
    v.thrust_state = x                       # the collective's lag has settled
    v.set_rates((0.0, 0.0, 0.0), x)
    t = 1.0
    _steps(v, t)
    g = vp.body.gravity_m_s2
    acc_d = g * (1.0 - (x / (x * (1.0 + hover_error))) ** vp.thrust_exponent)
    assert v.body.pos_ned_m[2] == pytest.approx(-1000.0 + 0.5 * acc_d * t * t, abs=1e-6)
    assert v.body.vel_ned_m_s[2] == pytest.approx(acc_d * t, abs=1e-6)
    assert v.thrust_n == pytest.approx(vp.body.mass_kg * (g - acc_d), rel=1e-12)


def test_disarmed_on_the_ground_rests_while_the_clock_runs():
    v = Vehicle(FLAVOURS["ardupilot"].vehicle, pos_ned_m=(2.0, -1.0, 0.3), yaw_rad=0.7)
    start = (v.body.pos_ned_m, v.body.q_wxyz)
    _steps(v, 0.5)
    assert (v.body.pos_ned_m, v.body.q_wxyz) == start
    assert v.body.vel_ned_m_s == (0.0, 0.0, 0.0) and v.landed and not v.crashed
    assert v.t_s == pytest.approx(0.5, abs=1e-9) and v.body.t_s == pytest.approx(0.5, abs=1e-9)
    assert v.last_specific_force_frd == (0.0, 0.0, -v.p.body.gravity_m_s2)


def test_a_setpoint_acts_setpoint_delay_s_later_on_the_vehicle_clock():
    vp = FLAVOURS["px4"].vehicle.with_overrides(setpoint_delay_s=0.005)
    v = _airborne(vp)
    v.motors_on = True
    v.set_rates((0.3, 0.0, 0.0), 0.5)
    n_before = 0
    while v.rate_sp[0] == 0.0:
        v.step()
        n_before += 1
    # the step that starts at t = 5 ms applies it: five steps ran on the old setpoint
    assert n_before == 6 and v.rate_sp == [0.3, 0.0, 0.0]


def test_advance_in_one_call_equals_advance_millisecond_by_millisecond():
    """advance runs the physics steps between two events back to back: the bytes and the truth
    are those of advancing 1 ms at a time (every event checked after every step)."""
    runs = []
    for chunk_s, n in ((0.001, 700), (0.7, 1), (0.0037, 189)):
        sim, c = px4_airborne(seed=4, gust_std_m_s=0.4)
        c.sp((0.2, -0.1, 0.05), 0.5)
        out = b"".join(sim.advance(chunk_s) for _ in range(n))
        runs.append((out, sim.truth, sim.t_s))
    assert runs[0][2] == pytest.approx(runs[1][2]) and len(runs[0][0]) > 1000
    assert runs[0] == runs[1]
    # 189 x 3.7 ms = 699.3 ms: the first 699 physics steps, and the bytes of those steps
    assert runs[2][0] == runs[0][0][:len(runs[2][0])]
