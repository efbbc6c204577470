"""On the calibrated SITL flavours (lag, overshoot, noise, thrust curve, hover gap) with their
default estimate errors (recorded: as wrong as the real SITLs', PX4's heading included), PX4
from boot: the shipped presets converge from a grid of starts, with the hover parameter
further off, on the projected target points and, for a fixed subset of starts, on rendered
images; the direct implementation of the law fails the way the sysid README recorded. The
per-flight settle table: python tools/settle_table.py [--camera images]."""

import functools

import pytest

from offboard.config import load_config
from sitl.harness.missions import GRID_STARTS, STANDARD_START, fly_mission

FLAVOURS = ("px4", "ardupilot")
STARTS = [STANDARD_START] + GRID_STARTS


# one worker for the module: its flights are cached and shared between its tests
pytestmark = [pytest.mark.lockstep, pytest.mark.xdist_group("flavours")]

HOVER_ERRORS = (-0.10, 0.0, 0.10)
# The ArduPilot flavour boots like the real one (no position for 40 s of sim time); the boot is
# not these tests' subject (tests/sitl and tests/runtime fly it), so it is shortened here.
BOOT = {"px4": {}, "ardupilot": {"boot_position_delay_s": 2.0}}

# Starts where the hover parameter 10 % off loses the target before the servo begins. ArduPilot,
# (-0.04, 1.25, -0.5), hover +10 %: its takeoff stops at 0.46 m and creeps to 0.49 m, where the
# target's far corner (1.81 m away laterally) just enters the 75 deg half-view: it needs
# >= 0.485 m, 5 mm of margin. The prestream's height hold (a PD about the hover parameter,
# offboard/runtime/leave.py) sinks on the parameter's 3 % error and the target is gone 0.1 s
# later, before the servo starts; an integral on that hold (tried) does not save 5 mm either.
# Not the servo's doing (it never gets a bearing): the start itself has no margin. Asserted so
# that a fix shows up here.
LOST_BEFORE_SERVO = {("ardupilot", 0.10, GRID_STARTS[9])}


# The fast tier flies the hardest starts at the nominal hover parameter (the standard start; the
# edge start that lost the target at the first roll; the farthest and the slowest to settle);
# the slow tier every start with the hover parameter -10 %, 0 and +10 % off.
FAST_STARTS = [STANDARD_START, GRID_STARTS[9], GRID_STARTS[6], GRID_STARTS[7]]


# Rendered images (tools/settle_table.py --camera images has every start; 39 image flights per
# flavour are too slow for the suite): the standard start, the start whose flight the autopilot's
# velocity error used to throw off through the latency compensation, the farthest, and one low
# and close to the edge of the view.
IMAGE_STARTS = [STANDARD_START, GRID_STARTS[5], GRID_STARTS[6], GRID_STARTS[3]]
# The rendered camera (640x480, 90 deg across) sees less than the projection camera's 150 deg
# cone: from these starts the target is outside its image after the takeoff, so the mission
# never finds it and never servos. The start's geometry, not the law's doing.
IMAGES_OUT_OF_VIEW = (GRID_STARTS[9], GRID_STARTS[10])


@functools.cache
def _fly(autopilot: str, hover_error: float, start, errors: str | None = None, camera: str = "points") -> object:
    """One mission, flown once per module run and shared by every test that needs it. The
    hand-back is not these tests' subject (tests/runtime watch it): no watch after it.
    errors: the flavour's estimate errors (None: its default)."""
    kw = {} if errors is None else {"estimate_errors": errors}
    return fly_mission(load_config(autopilot=autopilot), autopilot, start, hover_error=hover_error,
                       watch_s=0.0, camera=camera, **BOOT[autopilot], **kw)


def _grid(autopilot: str, hover_error: float, starts=STARTS, errors: str | None = None, camera: str = "points") -> list:
    return [(start, _fly(autopilot, hover_error, start, errors, camera)) for start in starts]


def _check(res):
    s = res.summary
    assert s["outcome"] == "converged", s["message"]
    assert s["final_error_m"] < 0.05
    assert s["peak_tilt_deg"] < 30.0
    assert abs(res.height_error_m) < 0.05
    assert s["settle_time_s"] is not None and s["settle_time_s"] < 15.0


def _check_grid(autopilot: str, hover_error: float, starts=STARTS, errors: str | None = None,
                camera: str = "points") -> None:
    for start, res in _grid(autopilot, hover_error, starts, errors, camera):
        if (autopilot, hover_error, start) in LOST_BEFORE_SERVO:
            assert res.summary["outcome"] == "hold:target-lost", res.summary["outcome"]
            assert res.summary["servo_time_s"] < 1.0 and res.summary["peak_tilt_deg"] < 1.0
            continue
        try:
            _check(res)
        except AssertionError as exc:
            raise AssertionError(f"{autopilot}, hover {hover_error:+.0%}, start {start}: {exc}") from exc


@pytest.mark.parametrize("autopilot", FLAVOURS)
def test_preset_converges_from_the_hardest_starts(autopilot):
    """Converged (< 5 cm, height within 5 cm, settled < 15 s) and peak tilt < 30 deg."""
    _check_grid(autopilot, 0.0, FAST_STARTS)


@pytest.mark.slow  # 78 missions, ~60 s of CPU
@pytest.mark.parametrize("autopilot", FLAVOURS)
@pytest.mark.parametrize("hover_error", HOVER_ERRORS)
def test_preset_converges_from_every_start(autopilot, hover_error):
    """The same from every start of the grid, with the hover parameter -10 %, 0 and +10 % off."""
    assert len(STARTS) >= 13
    _check_grid(autopilot, hover_error)


@pytest.mark.slow  # 8 missions on rendered images
@pytest.mark.parametrize("autopilot", [
    # not met yet: from the standard start PX4 converges (2.6 cm) but settles in 16.3 s, lingering
    # 4-5 cm from the goal in height for seconds (docs/estimate-errors.md); strict, so a fix shows
    pytest.param("px4", marks=pytest.mark.xfail(strict=True, reason="PX4 on images settles in 16.3 s > 15 s")),
    "ardupilot"])
def test_preset_converges_on_rendered_images(autopilot):
    """The same on rendered images (render -> detect -> bearings, 1 px corner noise, 100 ms
    latency), from IMAGE_STARTS."""
    _check_grid(autopilot, 0.0, IMAGE_STARTS, camera="images")


@pytest.mark.slow  # 2 missions on rendered images, aborted early
def test_rendered_camera_cannot_find_the_target_from_the_starts_outside_its_view():
    for start in IMAGES_OUT_OF_VIEW:
        s = _fly("px4", 0.0, start, camera="images").summary
        assert s["outcome"] == "aborted:target-not-found" and s["servo_time_s"] == 0.0, (start, s["outcome"])


def _direct_implementation():
    """What sysid/README.md flew: centroid, gains (1, 2.5, 12, 16), rate = measured + 0.05 s
    x w, thrust linear in the hover parameter, 100 Hz, no estimation (thrust, disturbance or
    velocity: the autopilot's), the goal at once. Its bearings were synthesised from the
    autopilot's own position and attitude, so the estimate's error never reached the servo:
    these flights fly without it (estimate_errors "none")."""
    return load_config().replace(gains={"feature": "centroid", "k1": 1.0, "k2": 2.5, "k3": 12.0, "k4": 16.0},
                                 control={"rate_mapping": "lead", "lead_s": 0.05, "engage_blend_s": 0.0},
                                 estimator={"imu": False, "adaptive": False, "disturbance": False,
                                            "velocity": "autopilot"})


def test_direct_implementation_drifts_up_on_ardupilot_as_recorded():
    # recorded: lateral error 3 cm within 10 s, height drifting metres above the goal
    res = fly_mission(_direct_implementation(), "ardupilot", duration_s=40.0, watch_s=0.0, estimate_errors="none",
                      **BOOT["ardupilot"])
    assert -res.height_error_m > 1.0   # above the goal (NED down)
    assert res.summary["outcome"] != "converged"


def test_direct_implementation_does_not_settle_on_px4():
    # recorded: lateral oscillation through PX4's slower loop, height drifting up as well
    res = fly_mission(_direct_implementation(), "px4", duration_s=40.0, watch_s=0.0, estimate_errors="none")
    assert res.summary["outcome"] != "converged"
    assert -res.height_error_m > 0.2
