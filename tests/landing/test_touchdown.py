"""The product's land detector (PX4's three stages) and the truth judge of a touchdown."""

import pytest

from offboard.runtime.touchdown import CONTACT_TOL_M, LandDetector, TouchdownWatch

pytestmark = pytest.mark.unit

HOVER, THR_MIN = 0.5, 0.08


def run(det, seconds, thrust, vz, rate=0.0, t0=0.0, dt=0.01):
    t, stages = t0, []
    for _ in range(int(round(seconds / dt))):
        t += dt
        stages.append(det.update(t, thrust, HOVER, vz, rate))
    return t, stages


def test_three_stages_each_a_third_of_the_trigger_time():
    det = LandDetector(THR_MIN, vz_max_m_s=0.25, trigger_s=0.9)
    t, stages = run(det, 1.2, thrust=THR_MIN, vz=0.0)
    first = {s: 0.01 * stages.index(s) for s in (1, 2, 3)}   # s after the first sample
    # ground contact after 0.3 s, maybe landed 0.3 s later, landed 0.3 s after that (10 ms steps)
    assert [first[s] for s in (1, 2, 3)] == pytest.approx([0.3, 0.6, 0.9], abs=0.0101)
    assert stages[-1] == 3


@pytest.mark.parametrize("thrust, vz, rate, stage", [
    (0.5, 0.0, 0.0, 0),                                   # hovering on the ground: not landed
    (THR_MIN + 0.3 * (HOVER - THR_MIN) + 1e-3, 0.0, 0.0, 0),   # just above the low-thrust line
    (THR_MIN + 0.2 * (HOVER - THR_MIN), 0.0, 0.0, 1),          # contact, but not minimum thrust
    (THR_MIN, 0.3, 0.0, 0),                                # still descending: no contact
    (THR_MIN, 0.0, 0.5, 1),                                # rotating: not maybe-landed
])
def test_every_condition_is_needed(thrust, vz, rate, stage):
    det = LandDetector(THR_MIN, 0.25, 1.0)
    _t, stages = run(det, 3.0, thrust, vz, rate)
    assert max(stages) == stage


def test_a_condition_lost_drops_the_stages_at_once_and_the_vz_gate_widens_when_maybe_landed():
    det = LandDetector(THR_MIN, 0.25, 0.9)
    t, _ = run(det, 0.7, THR_MIN, 0.0)
    assert det.stage == 2
    t, stages = run(det, 0.05, THR_MIN, 0.7, t0=t)     # 0.7 m/s > 2.5 x 0.25: moving
    assert stages[0] == 0
    det = LandDetector(THR_MIN, 0.25, 0.9)
    t, _ = run(det, 0.7, THR_MIN, 0.0)
    t, stages = run(det, 0.5, THR_MIN, 0.4, t0=t)
    assert min(stages) >= 2 and stages[-1] == 3         # 0.4 m/s < 0.625: the widened gate holds
    det = LandDetector(THR_MIN, 0.25, 0.9)
    _t, stages = run(det, 1.0, THR_MIN, 0.4)
    assert max(stages) == 0                              # ... which a vehicle not yet down never gets


def test_watch_measures_where_and_how_fast_and_sees_a_bounce():
    w = TouchdownWatch(rest_height_m=0.0, pad_ned_m=(1.0, 2.0, 0.0))
    t, d, v = 0.0, -0.5, 0.3
    while d < -CONTACT_TOL_M - 1e-9:
        w.update(t, (1.03, 1.96, d))
        t, d = t + 0.01, d + v * 0.01
    w.update(t, (1.03, 1.96, 0.0))          # resting: the simulator's velocity is zero now
    assert w.contact_t_s == pytest.approx(t)
    assert w.error_m == pytest.approx(0.05, abs=1e-9)
    assert w.speed_m_s == pytest.approx(v, rel=1e-6)
    assert not w.bounced
    w.update(t + 0.01, (1.03, 1.96, -0.04))  # 4 cm: still in contact by the watch's tolerance
    assert not w.bounced
    w.update(t + 0.02, (1.03, 1.96, -0.08))
    assert w.bounced


def test_watch_prefers_the_velocity_the_truth_reports():
    w = TouchdownWatch()
    w.update(0.0, (0.0, 0.0, -0.1), (0.0, 0.0, 0.42))
    w.update(0.01, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert w.speed_m_s == pytest.approx(0.42)


def test_watch_ignores_a_truth_sample_repeated_between_ticks():
    # truth at 50 Hz, ticks at 100 Hz: every sample seen twice; the speed is still the fall's
    w = TouchdownWatch()
    for i in range(400):
        d = -0.4 + 0.25 * 0.02 * (i // 2)
        w.update(0.01 * i, (0.0, 0.0, min(d, 0.0)))
    assert w.contact_t_s is not None and w.speed_m_s == pytest.approx(0.25, rel=1e-6)
