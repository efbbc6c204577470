"""pytest fixtures for testing code against the product's link to a simulated autopilot.

Registered through the `pytest11` entry point of the `offboard` package: installing the
package (`pip install offboard` or `pip install -e .`) makes them available in any project,
no conftest needed. Each fixture is a `sitl.harness.testing.SimBench`: a `VehicleLink`
(the product's pymavlink link over memory) with lockstep clock control and fault injection,
already connected with telemetry flowing. Closed at the end of the test.

- `px4_link`: PX4 1.18 (emulated), standing on the ground at the NED origin, disarmed.
- `ardupilot_link`: ArduCopter 4.7 (emulated), likewise.
- `sim_vehicle`: parametrized over both autopilots: a test using it runs once per autopilot.
- `vehicle_factory`: `vehicle_factory("ardupilot", seed=3, params={...}, connect=False)` for
  any other setup (SimBench's arguments); every bench made is closed after the test.

Tests using these fixtures and carrying no tier (unit, lockstep, realtime) are marked `lockstep` (in-process, no sockets, no wall clock).
The testing module is imported lazily so loading the plugin costs nothing for other tests.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

FIXTURES = ("px4_link", "ardupilot_link", "sim_vehicle", "vehicle_factory")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "lockstep: the in-process SITL in lockstep, no sockets or wall clock")


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        tiered = any(item.get_closest_marker(t) for t in ("unit", "lockstep", "realtime"))
        if set(FIXTURES) & set(getattr(item, "fixturenames", ())) and not tiered:
            item.add_marker(pytest.mark.lockstep)


@pytest.fixture
def vehicle_factory() -> Iterator[Callable[..., Any]]:
    """Make SimBench(autopilot, **kwargs) objects; all are closed after the test."""
    from sitl.harness.testing import SimBench

    made: list[SimBench] = []

    def make(autopilot: str = "px4", **kwargs: Any) -> SimBench:
        bench = SimBench(autopilot, **kwargs)
        made.append(bench)
        return bench

    yield make
    for bench in made:
        bench.close()


@pytest.fixture
def px4_link(vehicle_factory):
    """The product's link to an emulated PX4 on the ground, connected, telemetry flowing."""
    return vehicle_factory("px4")


@pytest.fixture
def ardupilot_link(vehicle_factory):
    """The product's link to an emulated ArduCopter on the ground, connected, telemetry flowing."""
    return vehicle_factory("ardupilot")


@pytest.fixture(params=("px4", "ardupilot"))
def sim_vehicle(request, vehicle_factory):
    """Either autopilot in turn: the test runs once for PX4 and once for ArduPilot."""
    return vehicle_factory(request.param)
