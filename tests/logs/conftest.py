"""Shared fixtures: one synthetic flight recorded through FlightRecorder (with its .tlog),
and the real autopilot logs under tests/data/logs/."""

from pathlib import Path

import pytest

from offboard.logs.synthetic import synthetic_flight

DATA = Path(__file__).resolve().parents[1] / "data" / "logs"


@pytest.fixture(scope="session")
def flight(tmp_path_factory):
    """(log folder, synthetic_flight summary) of a 10 s flight with a target loss."""
    d = tmp_path_factory.mktemp("flight") / "log"
    summary = synthetic_flight(d)
    return d, summary


@pytest.fixture(scope="session")
def px4_ulg() -> Path:
    """PX4 1.18 SIH sysid flight, written by PX4 itself."""
    return DATA / "px4-1.18-sih-sysid.ulg"


@pytest.fixture(scope="session")
def ardu_bin() -> Path:
    """ArduCopter 4.7-dev SITL sysid flight (GUIDED_NOGPS), written by ArduPilot itself."""
    return DATA / "arducopter-4.7dev-sysid.bin"
