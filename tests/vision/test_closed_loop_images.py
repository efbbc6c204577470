"""render -> detect -> bearings -> law -> MAVLink on the calibrated SITL flavours, judged by
the TRUE position: the realistic default camera (640x480, 90 deg HFOV, looking down), 30 Hz
frames with 100 ms latency, sensor noise and blur on the image and 1 px (1 sigma) of extra
noise on every detected corner."""

import pytest

from offboard.config import load_config
from offboard.vision.render import RenderOptions
from sitl.harness.render_loop import STANDARD_START, fly_on_images

pytestmark = pytest.mark.lockstep
NOISY = RenderOptions(noise_gray=4.0, blur_px=0.6, seed=1)
# ArduPilot's EKF has no position for 40 s of sim time after boot, like the real one (and the
# camera renders and detects at 30 Hz all the while): 2 s here, the boot is not the subject
BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_converges_on_rendered_images_from_the_standard_start(autopilot):
    f = fly_on_images(load_config(autopilot=autopilot), autopilot, STANDARD_START, options=NOISY,
                      rate_hz=30.0, latency_s=0.1, corner_noise_px=1.0, **BOOT[autopilot])
    assert f.outcome == "converged", (f.message, f.failsafes)
    assert f.final_error_m < 0.05
    assert not f.failsafes
    assert f.frames_used > 200  # the law flew on images, not on something else


def test_target_starting_at_the_image_corner_is_kept_while_the_vehicle_tilts():
    """The target centre starts 10 px from the image edge (2.5, 1.8 m off at 2.5 m): the first
    tilt takes markers out of view; the missing points are predicted from the markers still
    seen for the law (the velocity filter's fix takes the measured ones only: the predicted
    ones at the edge were metres off and threw the velocity off), and it converges."""
    f = fly_on_images(load_config(autopilot="px4"), "px4", (2.5, 1.8, -2.5), options=NOISY, corner_noise_px=1.0)
    assert f.outcome == "converged", (f.message, f.failsafes)
    assert f.final_error_m < 0.05 and not f.failsafes
    assert f.frames_lost > 0 and f.frames_partial > 0   # the hard part did happen


def test_a_camera_that_stops_delivering_ends_in_the_target_lost_hold():
    f = fly_on_images(load_config(autopilot="ardupilot"), "ardupilot", STANDARD_START, camera_stop_at_s=2.0,
                      duration_s=10.0, **BOOT["ardupilot"])
    assert f.outcome == "hold:target-lost", (f.outcome, f.message)
    assert [k for _, k, _ in f.failsafes] == ["target-lost"]
    t_fs = f.failsafes[0][0]
    assert 2.0 < t_fs < 2.0 + 0.4 + 0.5 + 0.2  # frame age limit + the mission's target timeout


@pytest.mark.slow  # two image flights (~9 s of CPU); images are flown in the fast tier by the others
def test_latency_compensation_is_what_makes_200_ms_flyable():
    """200 ms from exposure to bearings: rotating the bearings by the attitude change since
    capture converges; using the frame as it is does not (the delayed rotation feeds back)."""
    cfg = load_config(autopilot="px4")
    # 25 s: fusing each frame once at its capture time settles image flights later than the
    # old per-tick fusion did (not within 15 s here at 200 ms); uncompensated still loses the target
    kw = dict(options=NOISY, corner_noise_px=1.0, latency_s=0.2, duration_s=25.0)
    good = fly_on_images(cfg, "px4", STANDARD_START, compensate=True, **kw)
    raw = fly_on_images(cfg, "px4", STANDARD_START, compensate=False, **kw)
    assert good.outcome == "converged" and good.final_error_m < 0.05, good.message
    assert raw.outcome != "converged" and raw.final_error_m > 0.1


def test_teach_by_showing_then_the_controller_returns_there():
    """A frame seen at a tilted hover 20 cm off the default goal is taught; flying on images
    from the standard start with the taught [desired] goes back to where it was taught."""
    import math

    from offboard.frames import euler_to_quat
    from offboard.vision.camera import default_camera
    from offboard.vision.detect import TargetLocator
    from offboard.vision.teach import teach
    from offboard.vision.render import target_renderer
    from offboard.vision.settings import target_from_config

    cfg = load_config(autopilot="ardupilot")
    shown, q = (0.2, -0.1, -2.1), euler_to_quat(math.radians(4), math.radians(-3), math.radians(25))
    cam, target = default_camera(), target_from_config(cfg)
    b = TargetLocator(cam, target).bearings(target_renderer(cam, target).render(shown, q))
    taught = teach([type("S", (), {"q_wxyz": q, "bearings_frd": b, "t_s": 0.0})()], cfg.target.points_m)
    assert math.dist(taught.position_m, shown) < 0.01
    f = fly_on_images(cfg.replace(desired={"position_m": list(taught.position_m)}), "ardupilot", STANDARD_START,
                      options=NOISY, corner_noise_px=1.0, **BOOT["ardupilot"])
    assert f.outcome == "converged", f.message
    assert f.final_error_m < 0.05  # judged against the taught goal, which is within 1 cm of the shown pose
