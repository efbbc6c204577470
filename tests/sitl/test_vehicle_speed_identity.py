"""Vehicle.step_n(n) (the lockstep hot path, sitl/vehicle_steps.py) leaves exactly the state that
n calls of Vehicle.step() leave: every float bit for bit, on random states of both flavours, in
every inner-loop mode, with delayed setpoints falling due mid-batch, touch-downs, take-offs,
tilt-error clamps, wind and gusts."""

from __future__ import annotations

import copy
import math
import random

import pytest

from sitl.flavours import FLAVOURS
from sitl.vehicle import Vehicle


def _snapshot(v: Vehicle) -> str:
    """Every attribute of the vehicle and its body, floats by repr (exact)."""
    st = {k: val for k, val in vars(v).items() if k not in ("p", "rng", "body")}
    st["body.x"] = list(v.body.x)
    st["body.t_s"] = v.body.t_s
    st["rng"] = v.rng.getstate()
    st["sf"] = v.last_specific_force_frd
    return repr(sorted(st.items()))


def _random_vehicle(rnd: random.Random, flavour: str) -> Vehicle:
    vp = FLAVOURS[flavour].vehicle
    kw: dict = {}
    if rnd.random() < 0.3:
        kw["wind_ned_m_s"] = tuple(rnd.uniform(-3, 3) for _ in range(3))
    if rnd.random() < 0.3:
        kw["gust_std_m_s"] = rnd.uniform(0.1, 1.0)
    if rnd.random() < 0.2:
        kw["setpoint_delay_s"] = rnd.choice([0.0, 0.0005, 0.0037])
    if rnd.random() < 0.2:
        kw["max_tilt_error_rad"] = rnd.uniform(0.05, 0.3)
    v = Vehicle(vp.with_overrides(**kw), seed=rnd.randrange(1000), pos_ned_m=(0.3, -0.2, 0.0),
                hover_error=rnd.uniform(-0.2, 0.3), yaw_rad=rnd.uniform(-3, 3))
    v.motors_on = rnd.random() < 0.85
    airborne = rnd.random() < 0.8
    if airborne:
        b = v.body
        qv = [rnd.gauss(0, 1) for _ in range(4)]
        qv[0] += 3.0 * rnd.random()
        n = math.sqrt(sum(c * c for c in qv))
        b.set_state(pos_ned_m=(rnd.uniform(-5, 5), rnd.uniform(-5, 5), rnd.choice([-0.01, -0.05, -1.0, -4.0])),
                    vel_ned_m_s=(rnd.uniform(-2, 2), rnd.uniform(-2, 2), rnd.uniform(-1, 4)),
                    q_wxyz=tuple(c / n for c in qv),
                    rate_frd_rad_s=tuple(rnd.uniform(-2, 2) for _ in range(3)))
        v.on_ground = False
        v.thrust_state = rnd.uniform(0, 1)
        v._integ[:] = [rnd.uniform(-1, 1) for _ in range(3)]
        v._acc[:] = [rnd.uniform(-5, 5) for _ in range(3)]
        v.rate_ff[:] = [rnd.uniform(-1, 1) for _ in range(3)]
        v._prev_rate[:] = [rnd.uniform(-2, 2) for _ in range(3)]
    for _ in range(rnd.randrange(4)):
        v.update_env(0.01)
    return v


def _random_setpoint(rnd: random.Random, v: Vehicle) -> None:
    kind = rnd.randrange(3)
    rate = tuple(rnd.uniform(-3, 3) for _ in range(3))
    thr = rnd.choice([rnd.uniform(0, 1), -0.1, 1.2, v.hover_true])
    if kind == 0:
        v.set_rates(rate, thr)
    elif kind == 1:
        v.integrate_rates(rate, thr)
    else:
        qv = [1.0] + [rnd.gauss(0, 0.4) for _ in range(3)]
        n = math.sqrt(sum(c * c for c in qv))
        v.set_attitude(tuple(c / n for c in qv), thr, rate)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_step_n_equals_n_steps(flavour: str) -> None:
    rnd = random.Random(20261216 + len(flavour))
    for _ in range(150):
        v = _random_vehicle(rnd, flavour)
        for _ in range(rnd.randrange(3)):
            _random_setpoint(rnd, v)
            for _ in range(rnd.randrange(3)):
                v.step()
        a, b = copy.deepcopy(v), copy.deepcopy(v)
        for _ in range(4):                      # batches with events (setpoints, env) between
            n = rnd.choice([1, 2, 3, 7, 10, 33])
            for _ in range(n):
                a.step()
            b.step_n(n)
            assert _snapshot(a) == _snapshot(b)
            if rnd.random() < 0.5:
                s = rnd.getstate()
                _random_setpoint(rnd, a)
                rnd.setstate(s)
                _random_setpoint(rnd, b)
            if rnd.random() < 0.3:
                a.update_env(0.01)
                b.update_env(0.01)
            if rnd.random() < 0.1:
                a.motors_on = b.motors_on = not a.motors_on


def test_step_n_covers_touchdown_and_rest() -> None:
    """A descent onto the ground mid-batch, then the disarmed rest, in one long batch each."""
    vp = FLAVOURS["px4"].vehicle
    v = Vehicle(vp, seed=3, pos_ned_m=(0.0, 0.0, 0.0))
    v.motors_on = True
    v.body.set_state(pos_ned_m=(0.0, 0.0, -0.3), vel_ned_m_s=(0.5, 0.0, 2.0))
    v.on_ground = False
    v.set_rates((0.1, 0.0, 0.0), 0.2)
    a, b = copy.deepcopy(v), copy.deepcopy(v)
    for _ in range(500):
        a.step()
    b.step_n(500)
    assert a.on_ground and _snapshot(a) == _snapshot(b)
    a.motors_on = b.motors_on = False
    for _ in range(300):
        a.step()
    b.step_n(300)
    assert _snapshot(a) == _snapshot(b)


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_step_n_covers_the_tilt_error_clamp(flavour: str) -> None:
    """Integrated attitude target running away from the vehicle: the clamp acts mid-batch."""
    vp = FLAVOURS[flavour].vehicle.with_overrides(max_tilt_error_rad=0.05)
    v = Vehicle(vp, seed=1, pos_ned_m=(0.0, 0.0, 0.0))
    v.motors_on = True
    v.body.set_state(pos_ned_m=(0.0, 0.0, -5.0))
    v.on_ground = False
    v.integrate_rates((4.0, -3.0, 2.0), v.hover_true)
    a, b = copy.deepcopy(v), copy.deepcopy(v)
    for n in (3, 50, 200):
        for _ in range(n):
            a.step()
        b.step_n(n)
        assert _snapshot(a) == _snapshot(b)
