"""Example: test your own code against the offboard link to a simulated PX4 or ArduPilot.

Copy this file into your project's tests; with `offboard` installed (`pip install -e .` of
this repository, or the package) pytest finds the fixtures by itself. Everything runs in
lockstep in memory: `now_s` is simulated time, no sockets, no sleeping, same result every run.
"""


def telemetry_fresh(link, now_s: float, max_age_s: float = 0.5) -> bool:
    """Your code under test: a guard that refuses to act on stale telemetry."""
    return link.last_rx_s is not None and now_s - link.last_rx_s < max_age_s


def test_takeoff_with_the_autopilots_own_recipe(sim_vehicle):  # once for PX4, once for ArduPilot
    link = sim_vehicle  # a VehicleLink to the simulated autopilot, connected, telemetry flowing
    assert link.wait(link.set_mode("takeoff", link.now_s)).ok
    assert link.wait(link.arm(True, link.now_s)).ok
    assert link.wait(link.takeoff(3.0, link.now_s)).ok
    link.run_until(lambda: link.pos_ned_m[2] < -2.8, timeout_s=30.0)  # NED: up is negative D
    assert link.armed and abs(link.true_pos_ned_m[2] + 3.0) < 0.5  # the simulator's truth agrees


def test_guard_sees_link_loss_and_recovery(px4_link):
    assert telemetry_fresh(px4_link, px4_link.now_s)
    with px4_link.fault("link-loss"):  # nothing gets through, either way
        assert px4_link.advance(1.0) == []  # no observations for 1 s of simulated time
        assert not telemetry_fresh(px4_link, px4_link.now_s)
    px4_link.advance(0.2)
    assert telemetry_fresh(px4_link, px4_link.now_s)


def test_ardupilot_refuses_to_arm_in_land(ardupilot_link):
    assert ardupilot_link.wait(ardupilot_link.set_mode("land", ardupilot_link.now_s)).ok
    assert not ardupilot_link.wait(ardupilot_link.arm(True, ardupilot_link.now_s)).ok


def test_any_other_setup_from_the_factory(vehicle_factory):
    bench = vehicle_factory("px4", seed=7, start_pos_ned_m=(2.0, 0.0, 0.0), params={"COM_OF_LOSS_T": 2.0})
    assert abs(bench.true_pos_ned_m[0] - 2.0) < 1e-6  # the simulator's truth, not the estimate
