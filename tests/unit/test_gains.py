"""The gain checker rejects gains that violate each inequality, one test per inequality."""

import subprocess
import sys

import numpy as np
import pytest

from offboard.config import load_config
from offboard.control.gains import check_gains, qform_min_eig, theorem1

CFG = load_config()
pytestmark = pytest.mark.unit


def _report(**gains):
    return check_gains(CFG.replace(gains=gains))


def _failed(report):
    return [i.name for i in report.inequalities if not i.holds]


def test_default_gains_pass_everything():
    r = _report()
    assert r.ok, r.text()
    assert 0 < r.lam_min < r.lam_max


def test_bounds_match_q_at_the_desired_pose():
    # Q at the desired pose must lie inside the reported bounds
    from offboard.control.features import desired_bearings_ned, q_matrix

    pts = CFG.target.points_m
    b = desired_bearings_ned(pts, CFG.desired.position_m)
    r = [float(np.linalg.norm(np.subtract(p, CFG.desired.position_m))) for p in pts]
    eig = np.linalg.eigvalsh(q_matrix(b, r, CFG.weights))
    rep = _report()
    assert rep.lam_min <= eig.min() and eig.max() <= rep.lam_max


def test_k1_must_be_positive():
    assert "k1 > 0" in [i.name for i in theorem1(0.1, 1.0, -1.0, 2.5, 16, 20) if not i.holds]


def test_k2_below_lam_max_is_rejected():
    r = _report(k2=1.5)
    assert "k2 > lam_max" in _failed(r) and not r.ok
    assert "k2 > lam_max fails" in r.text()


def test_k3_too_small_is_rejected_with_its_shortfall():
    r = _report(k3=10.0)
    assert _failed(r) == ["k3 > k1 lam_max (1/lam_min + 1/(k2 - lam_min))"]
    assert not r.ok and "short by 5.2" in r.text()


def test_k4_too_small_is_rejected():
    r = _report(k4=15.0)
    assert _failed(r) == ["k4 > k1 (lam_max/lam_min + (k2 - lam_min)/(k2 - lam_max))"]
    assert not r.ok


def test_quadratic_form_is_exact_where_theorem1_is_conservative():
    # the Lyapunov form can be definite where Theorem 1's sufficient bounds fail ...
    r = _report(k3=14.0)
    assert not r.theorem1_ok and r.qform_ok
    # ... and it fails when k2 is too small for the range (q = k2 makes a diagonal entry zero)
    assert qform_min_eig(np.array([[2.6]]), 1.0, 2.5, 16, 20) < 0


def test_time_scale_check_rejects_gains_too_fast_for_the_inner_loop():
    # DERIVATION.md: (2, 4, 30, 30) diverges through a 50 ms rate loop at 50 Hz
    cfg = CFG.replace(gains={"k1": 2.0, "k2": 4.0, "k3": 30.0, "k4": 30.0}, control={"rate_hz": 50.0})
    r = check_gains(cfg)
    assert not r.timescale_ok and not r.ok
    assert any("too fast for the inner loop" in f for f in r.failures())


def test_cli_exit_status(tmp_path):
    ok = subprocess.run([sys.executable, "-m", "offboard.cli", "check-gains"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "all hold" in ok.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text("[gains]\nk4 = 12.0\n")
    r = subprocess.run([sys.executable, "-m", "offboard.cli", "check-gains", "--config", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "k4 > k1" in r.stdout
    bad.write_text("[gains]\nk5 = 12.0\n")
    r = subprocess.run([sys.executable, "-m", "offboard.cli", "check-gains", "--config", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "unknown key gains.k5" in r.stderr and "Traceback" not in r.stderr


def test_check_gains_rejects_an_impossible_view_given_as_params():
    # a desired pose below the target passed check-gains and crashed in sim; typed params
    # built by hand (not through the config layer) are checked by the core itself
    import dataclasses

    from offboard.errors import GeometryError

    p = CFG.gain_check_params()
    below = dataclasses.replace(p, target=dataclasses.replace(p.target, desired_pos_ned_m=(0.0, 0.0, 2.0)))
    with pytest.raises(GeometryError, match="invisible side") as exc:
        check_gains(below)
    assert exc.value.role == "desired"
    one_point = dataclasses.replace(p, target=dataclasses.replace(p.target, points_ned_m=((0.0, 0.0, 0.0),), weights=(1.0,)))
    with pytest.raises(GeometryError, match="one line of sight"):
        check_gains(one_point)


def test_cli_names_the_key_of_a_pose_below_the_target(tmp_path):
    bad = tmp_path / "below.toml"
    bad.write_text("[desired]\nposition_m = [0.0, 0.0, 2.0]\n")
    r = subprocess.run([sys.executable, "-m", "offboard.cli", "check-gains", "--config", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "desired.position_m" in r.stderr and "invisible side" in r.stderr
    assert "Traceback" not in r.stderr
