"""The pure core takes typed parameters: importing it loads neither the config layer nor TOML,
and the config layer builds exactly what the core needs."""

import subprocess
import sys

import pytest

from offboard.config import load_config
from offboard.control.controller import Controller
from offboard.control.params import ControllerParams, GainCheckParams

pytestmark = pytest.mark.unit


def test_importing_the_core_loads_no_config_and_no_toml():
    code = ("import sys, offboard.control.controller, offboard.control.gains, offboard.control.margins, "
            "offboard.safety.envelope, offboard.safety.watchdog; "
            "print(sorted(m for m in sys.modules if m.startswith('offboard.config') or m == 'tomllib'))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


@pytest.mark.parametrize("autopilot", [None, "px4", "ardupilot"])
def test_config_builds_the_core_params(autopilot):
    cfg = load_config(autopilot=autopilot)
    p = cfg.controller_params()
    assert isinstance(p, ControllerParams) and isinstance(cfg.gain_check_params(), GainCheckParams)
    assert (p.law.k1, p.law.k4, p.law.feature) == (cfg.gains.k1, cfg.gains.k4, cfg.gains.feature)
    assert p.mapping.lead_s == cfg.control.lead_s and p.limits.max_tilt_deg == cfg.limits.max_tilt_deg
    assert p.target.weights == cfg.weights and p.hover_thrust_norm == cfg.vehicle.hover_thrust_norm
    # a Config and its params give the same controller
    a, b = Controller(cfg), Controller(p)
    assert a.sstar_ned == b.sstar_ned and a.params == b.params
