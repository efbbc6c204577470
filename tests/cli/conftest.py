"""One synthetic flight log (offboard/logs/synthetic.py, 10 s with a target loss) for the CLI tests."""

import pytest

from offboard.logs.synthetic import synthetic_flight


@pytest.fixture(scope="session")
def flight(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli-flight") / "log"
    synthetic_flight(d)
    return d
