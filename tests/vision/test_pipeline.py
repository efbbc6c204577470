"""ImageBearings: attitude at capture time from telemetry, latency compensation, a camera
that stops, frames with no target, errors never escape."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from offboard.frames import euler_to_quat
from offboard.vision.camera import default_camera
from offboard.vision.detect import MarkerTarget, angle_between
from offboard.vision.pipeline import AttitudeHistory, Frame, ImageBearings, slerp
from offboard.vision.render import target_points_ned, target_renderer
from offboard.vision.render_source import RenderedFrames

pytestmark = pytest.mark.unit
TARGET = MarkerTarget()
CAM = default_camera()
POS = (0.2, -0.1, -2.0)


def _q(t):
    """A vehicle rocking in roll and turning in yaw (about 0.6 rad/s each)."""
    return euler_to_quat(0.12 * math.sin(5.0 * t), 0.05, 0.6 * t)


def _fly(compensate, latency_s=0.1, transport_s=0.004, clock_offset_s=123.0):
    r = target_renderer(CAM, TARGET)
    now = {"t": 0.0}
    truth = lambda: SimpleNamespace(pos_ned_m=POS, q_wxyz=_q(now["t"]))  # noqa: E731
    frames = RenderedFrames(r, truth, rate_hz=30.0, latency_s=latency_s)
    ib = ImageBearings(CAM, TARGET, frames, compensate=compensate)
    worst = 0.0
    for k in range(120):
        t = k * 0.01
        now["t"] = t
        # telemetry: vehicle clock = host clock - offset, arriving transport_s late
        obs = SimpleNamespace(t_s=t - transport_s - clock_offset_s, t_host_s=t, q_wxyz=_q(t - transport_s))
        b = ib(obs)
        if t > 0.3:
            assert b is not None
            truth_now = r.true_bearings(target_points_ned(TARGET), POS, _q(t - transport_s))
            worst = max(worst, max(angle_between(a, c) for a, c in zip(b, truth_now)) / CAM.pixel_angle_rad)
    return worst, ib


def test_latency_compensation_removes_the_rotation_during_the_delay():
    comp, ib = _fly(True)
    raw, _ = _fly(False)
    assert comp < 1.5, comp      # within about a pixel of the bearings of now
    assert raw > 10.0 * comp     # what 100 ms of rotation does without it
    assert ib.frames_used >= 25 and ib.errors == 0


def test_attitude_history_interpolates_and_clamps():
    h = AttitudeHistory()
    q0, q1 = euler_to_quat(0, 0, 0.0), euler_to_quat(0, 0, 0.2)
    h.add(SimpleNamespace(t_s=1.0, q_wxyz=q0, t_host_s=None))
    h.add(SimpleNamespace(t_s=1.1, q_wxyz=q1, t_host_s=None))
    mid = h.at(1.05)
    assert np.allclose(mid, euler_to_quat(0, 0, 0.1), atol=1e-12)
    assert h.at(0.0) == q0 and h.at(5.0) == q1
    assert np.allclose(slerp(q0, tuple(-c for c in q1), 1.0), q1)


class _Stops:
    def __init__(self, frame, until):
        self.frame, self.until = frame, until

    def latest(self, now_s):
        return self.frame if now_s < self.until else Frame(self.frame.image, self.frame.t_capture_s, self.frame.index)


def test_a_camera_that_stops_delivering_means_target_lost():
    img = target_renderer(CAM, TARGET).render(POS, (1.0, 0, 0, 0))
    ib = ImageBearings(CAM, TARGET, _Stops(Frame(img, 0.0, 1), 0.3), max_age_s=0.5)
    seen = [ib(SimpleNamespace(t_s=t, t_host_s=t, q_wxyz=(1.0, 0, 0, 0))) is not None for t in np.arange(0.0, 1.0, 0.05)]
    assert seen[:10] == [True] * 10 and not any(seen[11:])


class _Broken:
    def latest(self, now_s):
        raise OSError("camera unplugged")


@pytest.mark.parametrize("frames", [_Broken(), None, SimpleNamespace(latest=lambda now: Frame(None, now, 1)),
                                    SimpleNamespace(latest=lambda now: Frame(np.zeros((480, 640), np.uint8), now, 1)),
                                    SimpleNamespace(latest=lambda now: Frame(b"junk", float("nan"), 1))])
def test_faults_are_target_not_seen_never_an_exception(frames):
    ib = ImageBearings(CAM, TARGET, frames)
    for t in (0.0, 0.1):
        assert ib(SimpleNamespace(t_s=t, t_host_s=t, q_wxyz=(1.0, 0, 0, 0))) is None
    assert ib(SimpleNamespace(t_s=float("nan"), t_host_s=0.2, q_wxyz=(1.0, 0, 0, 0))) is None


def test_rendered_frames_have_rate_and_latency():
    r = target_renderer(CAM, TARGET)
    src = RenderedFrames(r, lambda: SimpleNamespace(pos_ned_m=POS, q_wxyz=(1.0, 0, 0, 0)), rate_hz=30.0, latency_s=0.1)
    got = [(t, src.latest(t)) for t in np.arange(0.0, 1.0, 0.01)]
    assert all(f is None for t, f in got if t < 0.0999)
    for t, f in got:
        if f is not None:
            assert 0.1 - 1e-9 <= t - f.t_capture_s < 0.1 + 1 / 30 + 0.011
    assert 28 <= src.rendered <= 31


def test_tracking_window_gives_the_same_bearings_as_the_whole_frame():
    r = target_renderer(CAM, TARGET)
    path = [((0.8 - 0.02 * k, -0.5 + 0.015 * k, -2.6 + 0.01 * k), euler_to_quat(0.05, -0.04, 0.3 + 0.01 * k)) for k in range(40)]
    frames = [r.render(p, q) for p, q in path]
    tracked = ImageBearings(CAM, TARGET, track=True)
    full = ImageBearings(CAM, TARGET, track=False)
    for f in frames:
        a, b = tracked.locate(f), full.locate(f)
        assert a.bearings_frd is not None
        assert np.max(np.abs(a.bearings_frd - b.bearings_frd)) * 320.0 < 0.05  # px
    assert tracked.full_searches <= 2 and full.full_searches == len(frames)
    # the target jumping out of the window: found again in the whole frame
    n = tracked.full_searches
    far = r.render((1.0, -0.7, -2.0), (1.0, 0, 0, 0))
    v = tracked.locate(far)
    assert v.bearings_frd is not None and all(v.measured) and tracked.full_searches == n + 1


def _translating(translate, v_ned=(0.6, -0.4, 0.2), latency_s=0.15):
    r = target_renderer(CAM, TARGET)
    q = euler_to_quat(0.03, -0.02, 0.4)
    pos = lambda t: tuple(p0 + v * t for p0, v in zip((0.1, -0.1, -2.4), v_ned))  # noqa: E731
    now = {"t": 0.0}
    frames = RenderedFrames(r, lambda: SimpleNamespace(pos_ned_m=pos(now["t"]), q_wxyz=q), 30.0, latency_s)
    ib = ImageBearings(CAM, TARGET, frames, translate=translate)
    worst = 0.0
    for k in range(100):
        t = now["t"] = k * 0.01
        b = ib(SimpleNamespace(t_s=t, t_host_s=t, q_wxyz=q, vel_ned_m_s=v_ned))
        if t > 0.3:
            truth = r.true_bearings(target_points_ned(TARGET), pos(t), q)
            worst = max(worst, max(angle_between(a, c) for a, c in zip(b, truth)) / CAM.pixel_angle_rad)
    return worst


def test_translation_during_the_latency_is_removed_with_the_telemetry_velocity():
    moved = _translating(True)
    raw = _translating(False)
    assert moved < 0.6, moved   # detection noise level
    assert raw > 10.0        # 0.75 m/s for 150-183 ms at 2.4 m


def test_displacement_integrates_the_velocity_samples():
    """Each velocity held until the next sample: the integral of a step function, exactly (the
    times and velocities are binary fractions, so every product and sum is exact)."""
    h = AttitudeHistory(span_s=5.0)   # every sample kept
    for k in range(11):
        h.add(SimpleNamespace(t_s=0.125 * k, q_wxyz=(1.0, 0, 0, 0), t_host_s=None, vel_ned_m_s=(1.0, -2.0, 0.5 * k)))
    # from 0.25 to 0.75: samples 2..5 held for 0.125 s each; the vertical one is 0.5 k
    assert h.displacement(0.25, 0.75) == (0.5, -1.0, 0.125 * 0.5 * (2 + 3 + 4 + 5))
    assert h.displacement(0.3125, 0.4375) == (0.125, -0.25, 0.0625 * (0.5 * 2 + 0.5 * 3))
    assert h.displacement(-0.5, 0.0) == (0.5, -1.0, 0.0)          # before the oldest: held backwards
    assert h.displacement(1.25, 1.75) == (0.5, -1.0, 0.5 * 5.0)   # after the newest: held on
    assert h.displacement(0.3, 0.3) == (0.0, 0.0, 0.0)
    assert h.displacement(0.5, 0.25) == (0.0, 0.0, 0.0)
    h.add(SimpleNamespace(t_s=1.375, q_wxyz=(1.0, 0, 0, 0), t_host_s=None, vel_ned_m_s=None))
    assert h.displacement(1.0, 1.5) is None              # a sample without velocity in the span
    assert h.displacement(1.0, 1.375) == (0.375, -0.75, 0.125 * 0.5 * (8 + 9 + 10))   # ... ends at it


def test_velocities_of_any_number_type_are_held_as_floats():
    h = AttitudeHistory()
    for k, v in enumerate([np.float32([0.5, -0.25, 1.0]), [1, 2, 3], np.array([0.1, 0.2, 0.3])]):
        h.add(SimpleNamespace(t_s=0.5 * k, q_wxyz=(1.0, 0, 0, 0), t_host_s=None, vel_ned_m_s=v))
    assert all(type(c) is float for _, _, v in h._buf for c in v)
    assert h.displacement(0.0, 1.0) == (0.25 + 0.5, -0.125 + 1.0, 0.5 + 1.5)
