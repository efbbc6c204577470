"""The public testing API (sitl.harness.testing, the pytest plugin): what users rely on."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from offboard.link.base import VehicleLink
from offboard.types import Command
from sitl.harness.testing import SimBench

pytestmark = pytest.mark.lockstep
HERE = Path(__file__).resolve().parent


def test_bench_is_a_vehicle_link_and_its_clock_is_the_vehicles(px4_link):
    assert isinstance(px4_link, VehicleLink) and isinstance(px4_link.link, VehicleLink)
    assert px4_link.info.autopilot == "px4" and px4_link.observations
    t0 = px4_link.now_s
    px4_link.advance(0.37)
    assert px4_link.now_s == pytest.approx(t0 + 0.37, abs=1e-9) and px4_link.now_s == px4_link.sim.t_s
    assert px4_link.clock() == px4_link.now_s


def test_same_seed_same_calls_same_observations():
    def run(seed):
        b = SimBench("ardupilot", seed=seed)
        b.wait(b.set_mode("takeoff", b.now_s))
        b.wait(b.arm(True, b.now_s))
        b.wait(b.takeoff(2.0, b.now_s))
        return [(o.t_s, o.pos_ned_m, o.q_wxyz) for o in b.advance(3.0)]

    a, b, c = run(1), run(1), run(2)
    assert a == b and len(a) > 100
    assert a != c


def test_run_until_stops_on_simulated_time_and_says_what_it_waited_for(ardupilot_link):
    t0 = ardupilot_link.now_s
    with pytest.raises(TimeoutError, match=r"armed by itself not true after 1.5 s .*ardupilot.*disarmed"):
        ardupilot_link.run_until(lambda: ardupilot_link.armed, 1.5, what="armed by itself")
    assert ardupilot_link.now_s - t0 == pytest.approx(1.5, abs=0.011)
    assert ardupilot_link.run_until(lambda: True, 1.0) == 0.0


def test_telemetry_loss_keeps_heartbeats_and_nan_telemetry_never_reaches_the_caller(sim_vehicle):
    with sim_vehicle.fault("telemetry-loss"):
        assert sim_vehicle.advance(1.0) == []
        assert sim_vehicle.now_s - sim_vehicle.last_heartbeat_s < 0.5  # the link itself is alive
    assert sim_vehicle.advance(0.3)
    with sim_vehicle.fault("nan-telemetry"):
        got = sim_vehicle.advance(1.0)
    assert sim_vehicle.faults.corrupted > 10
    assert all(math.isfinite(x) for o in got for x in o.q_wxyz)
    assert all(math.isfinite(x) for o in sim_vehicle.advance(0.5) for x in o.q_wxyz)


def test_link_loss_cuts_both_directions(px4_link):
    with px4_link.fault("link-loss"):
        pend = px4_link.arm(True, px4_link.now_s)
        px4_link.advance(3.0)
        assert pend.done and not pend.ok and not px4_link.sim.armed  # the command never arrived
    assert px4_link.wait(px4_link.arm(True, px4_link.now_s)).ok and px4_link.sim.armed


def test_pump_false_leaves_the_bytes_to_the_code_under_test(px4_link):
    assert px4_link.advance(0.5, pump=False) == []
    got = px4_link.link.poll(px4_link.now_s)  # the code under test polls its link itself
    assert len(got) >= 20 and got[-1].t_s <= px4_link.now_s + 1e-6


def test_setpoints_reach_the_vehicle_and_the_pilot_can_take_over(vehicle_factory):
    b = vehicle_factory("px4", start_pos_ned_m=(1.0, 2.0, 0.0), seed=3)
    assert b.true_pos_ned_m[:2] == pytest.approx((1.0, 2.0))
    assert b.send_setpoint(Command(t_s=b.now_s, rate_frd_rad_s=(0.0, 0.0, 0.0), thrust_norm=0.3), b.now_s)
    b.pilot_set_mode("POSCTL")
    b.run_until(lambda: b.mode_name == "POSCTL", 1.0)
    with pytest.raises(ValueError, match="unknown fault"):
        b.set_fault("gremlins")
    with pytest.raises(ValueError, match="autopilot"):
        SimBench("betaflight")


def test_the_plugin_and_the_commands_are_registered_entry_points():
    plugins = {ep.name: ep.value for ep in entry_points(group="pytest11")}
    assert plugins.get("offboard_sitl") == "sitl.harness.pytest_plugin"
    cmds = {ep.name: ep.load() for ep in entry_points(group="offboard.commands")}
    assert set(cmds) >= {"sim", "tune", "sitl"}
    for mod in cmds.values():
        assert isinstance(mod.HELP, str) and callable(mod.add_arguments) and callable(mod.run)


def test_the_readme_example_passes_copied_into_an_empty_project(tmp_path):
    shutil.copy(HERE / "example_user_test.py", tmp_path / "test_my_vehicle_code.py")
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "5 passed" in r.stdout


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_signed_bench_obeys_and_an_unsigned_link_is_ignored(autopilot, vehicle_factory):
    key = bytes(range(32))
    signed = vehicle_factory(autopilot, signing_key=key)
    assert signed.wait(signed.arm(True, signed.now_s)).ok and signed.sim.armed
    stranger = vehicle_factory(autopilot, vehicle_key=key, connect=False)  # the link does not sign
    stranger.run_until(lambda: stranger.info is not None, 5.0)  # heartbeats still come
    pend = stranger.wait(stranger.arm(True, stranger.now_s))
    assert not pend.ok and not stranger.sim.armed  # no ACK: ignored, as a signing autopilot does
