"""The recalibrated PX4 flavour reproduces the real PX4's closed-loop roll limit cycle (issue 9
item 2): ../shared/logs/closed-loop/px4-1.18-sih-truthcam.* flew the OLD PX4 preset (as at
commit 75eeb4a) with bearings from the simulator's truth through PX4 1.18 SIH and never settled:
a sustained ~1.2 Hz body-rate oscillation and 0.1-0.27 m of residual error for 45 s. The
pre-calibration flavour converged to 2 mm instead, which is why the issue was filed.

Figures of the real flight, by sitl.calibration_sweep.oscillation on the log's measured rates
over 5 s windows after engagement (python tools/calibrate_limit_cycle.py --log
../shared/logs/closed-loop/px4-1.18-sih-truthcam.flight.jsonl.xz): peak 1.2 Hz in every window
from 5 to 45 s; roll band amplitude 0.14-0.39 rad/s, pitch 0.06-0.13; estimate error 0.13-0.21 m.

What the recalibrated flavour does (seed 0; seeds 1 and 2 alike): the same 1.2 Hz in every
window, never below 5 cm (0.06-0.10 m of truth error after 15 s), but a LARGER cycle, mostly in
pitch: roll 0.6-0.9 rad/s, pitch 1.7-2.0 (bounded by the preset's 2 rad/s rate limit), where the
real one stayed at 0.15-0.4 in roll. So this test asserts what reproduces (frequency, that it is
sustained, no settling) and that the cycle is at least as strong as the real one, not its size;
sitl/CALIBRATION.md says why the size is this sensitive.
"""

import pytest

from offboard.config import Config, config_from_dict
from sitl import calibration_sweep as cs
from sitl.vehicle import AxisLoop

# The resolved config of the real flight (its log header): default.toml + presets/px4.toml as
# on main at 75eeb4a. Pinned here so the test keeps flying the OLD design after presets change.
OLD_PX4_CONFIG = {
    "vehicle": {"mass_kg": 1.0, "hover_thrust_norm": 0.5},
    "target": {"points_m": [[0.5, 0.5, 0.0], [0.5, -0.5, 0.0], [-0.5, -0.5, 0.0], [-0.5, 0.5, 0.0]], "weights": []},
    "desired": {"position_m": [0.0, 0.0, -2.0]},
    "gains": {"k1": 1.0, "k2": 3.0, "k3": 4.0, "k4": 4.0, "k_yaw": 1.0, "feature": "conditioned",
              "depth_gain": 3.0, "depth_min_m": 1.9, "depth_max_m": 2.5, "view_cone_deg": 15.0},
    "limits": {"max_rate_rad_s": 2.0, "max_yaw_rate_rad_s": 1.0, "thrust_min_norm": 0.08, "thrust_max_norm": 0.9,
               "max_tilt_deg": 22.0, "tilt_time_s": 0.3, "max_thrust_rate_n_s": 50.0},
    "control": {"rate_hz": 100.0, "rate_mapping": "lead", "lead_s": 0.05, "inner_t50_s": 0.09,
                "inner_t90_s": 0.15, "rate_filter_hz": 0.0, "max_dt_s": 0.1},
    "estimator": {"imu": True, "adaptive": True, "gamma": 2.0, "motor_tau_s": 0.03, "accel_noise_m_s2": 5.0,
                  "slope_m_s2": 0.0},
    "camera": {"mount_rpy_deg": [0.0, 0.0, 0.0], "fov_deg": 150.0, "noise_rad": 0.0},
    "safety": {"target_timeout_s": 0.5, "telemetry_timeout_s": 0.3, "link_timeout_s": 1.5},
}
# keys added since, at the values that fly the old design (the goal at once, the autopilot's
# velocity, no disturbance term): their defaults changed
OLD_PX4_CONFIG["control"] = {**OLD_PX4_CONFIG["control"], "engage_blend_s": 0.0}
OLD_PX4_CONFIG["estimator"] = {**OLD_PX4_CONFIG["estimator"], "velocity": "autopilot", "disturbance": False}
# where the real flight engaged, relative to its goal (N, E, D of the start above the target)
START_NED_M = (-1.5, 1.0, -2.3)
SERVO_S = 45.0
REAL_PEAK_HZ = 1.2


def old_config() -> Config:
    """OLD_PX4_CONFIG restricted to the sections and keys today's schema knows (so a renamed or
    new key takes its default instead of breaking the flight)."""
    from offboard.errors import ConfigError

    data: dict = {}
    for sec, vals in OLD_PX4_CONFIG.items():
        for k, v in vals.items():
            try:
                config_from_dict({sec: {k: v}})
            except ConfigError:
                continue
            data.setdefault(sec, {})[k] = v
    return config_from_dict(data)


def fly(seed: int = 0, **overrides) -> dict:
    """The old preset on the PX4 flavour from START_NED_M for SERVO_S with truth bearings; the
    servo is never ended early. Returns the true body rates and errors after engagement."""
    from sitl.harness.missions import fly_servo_rates

    # the subject is the rate loop's phase, found and calibrated on the position-only estimate
    # error: the recorded PX4 velocity error would add a wander to the cycle being measured
    overrides.setdefault("estimate_errors", "position")
    return fly_servo_rates(old_config(), START_NED_M, SERVO_S, seed=seed, **overrides)


def windows(rec: dict, a_s: float, b_s: float) -> dict:
    """Oscillation (peak Hz, band amplitude rad/s) of roll and pitch rate and the truth error
    range over [a_s, b_s) after engagement."""
    idx = [i for i, t in enumerate(rec["t"]) if a_s <= t < b_s]
    t = [rec["t"][i] for i in idx]
    fp, ap = cs.oscillation(t, [rec["p"][i] for i in idx])
    fq, aq = cs.oscillation(t, [rec["q"][i] for i in idx])
    e = [rec["e"][i] for i in idx]
    return {"f_roll": fp, "a_roll": ap, "f_pitch": fq, "a_pitch": aq, "e_min": min(e), "e_max": max(e)}


@pytest.fixture(scope="module")
def recalibrated() -> dict:
    return fly(seed=0)


@pytest.mark.lockstep
def test_old_preset_limit_cycles_on_the_recalibrated_px4(recalibrated):
    rec = recalibrated
    assert rec["t"][-1] > SERVO_S - 1.0
    for a in range(15, 45, 5):
        w = windows(rec, a, a + 5)
        axis = "roll" if w["a_roll"] >= w["a_pitch"] else "pitch"
        # sustained, at the real flight's frequency (5 s windows resolve 0.2 Hz)
        assert abs(w[f"f_{axis}"] - REAL_PEAK_HZ) <= 0.25, (a, w)
        assert w[f"a_{axis}"] >= 0.14, (a, w)        # the real roll never fell below 0.14 rad/s
        assert w["e_max"] > 0.05, (a, w)              # never settled below 5 cm
    late = [e for t, e in zip(rec["t"], rec["e"]) if t >= 15.0]
    assert sum(e < 0.05 for e in late) < 0.2 * len(late)
    assert rec["summary"]["settle_time_s"] is None


@pytest.mark.lockstep
def test_the_pre_calibration_px4_flavour_converged_instead():
    """What the issue found: the old flavour's loop hides the cycle (the old preset settles)."""
    old = dict(setpoint_delay_s=0.02,
               roll=AxisLoop(kp_1_s=27.15, ki_1_s2=3.615, tau_motor_s=0.0494, acc_max_rad_s2=25.15, k_att_1_s=6.5),
               pitch=AxisLoop(kp_1_s=18.48, ki_1_s2=6.953, tau_motor_s=0.0355, acc_max_rad_s2=16.47, k_att_1_s=6.5))
    w = windows(fly(seed=0, **old), 30, 45)
    assert w["e_max"] < 0.02 and max(w["a_roll"], w["a_pitch"]) < 0.1, w
