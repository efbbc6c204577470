"""`offboard detect`, `offboard teach`, frame sources: JSON shape, annotation, clear errors."""

import argparse
import json
import math

import cv2
import numpy as np
import pytest

from offboard.config import load_config
from offboard.errors import ConfigError
from offboard.frames import euler_to_quat
from offboard.logs import format as fmt
from offboard.types import Observation
from offboard.vision.calibration import save_calibration
from offboard.vision.camera import CameraModel, default_camera
from offboard.vision.detect import MarkerTarget
from offboard.vision.sources import FolderSource, FrameSourceError, VideoSource, open_frames
from offboard.vision.teach import teach
from offboard.vision.render import target_points_ned, target_renderer

pytestmark = pytest.mark.unit
CAM = default_camera()
TARGET = MarkerTarget()


def _run(module, argv):
    p = argparse.ArgumentParser()
    module.add_arguments(p)
    return module.run(p.parse_args(argv))


@pytest.fixture(scope="module")
def frames_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    r = target_renderer(CAM, TARGET, extra_markers=((9, 1.2, 1.2, 0.2),))
    cv2.imwrite(str(d / "a_seen.png"), r.render((0.1, 0.0, -2.0), euler_to_quat(0.0, 0.0, 0.2)))
    cv2.imwrite(str(d / "b_away.png"), r.render((8.0, 0.0, -2.0), (1.0, 0, 0, 0)))
    cv2.imwrite(str(d / "c_black.png"), np.zeros((480, 640), np.uint8))
    (d / "d_corrupt.jpg").write_bytes(b"\xff\xd8\xff garbage")
    return d


def test_detect_json_has_the_documented_shape(frames_dir, tmp_path):
    from offboard.commands import detect

    out = tmp_path / "d.json"
    assert _run(detect, [str(frames_dir), "--json", str(out), "--annotate", str(tmp_path / "ann")]) == 0
    doc = json.loads(out.read_text())
    files = [f["file"] for f in doc["frames"]]
    assert files == ["a_seen.png", "b_away.png", "c_black.png", "d_corrupt.jpg"]
    a = doc["frames"][0]
    assert sorted(m["id"] for m in a["markers"]) == [0, 1, 2, 3, 9]
    for m in a["markers"]:
        assert len(m["corners_px"]) == 4 and all(len(c) == 2 for c in m["corners_px"])
        assert len(m["bearings_frd"]) == 4 and all(abs(math.hypot(*b) - 1) < 1e-5 for b in m["bearings_frd"])
    assert len(a["target_bearings_frd"]) == 4
    assert [f["target_bearings_frd"] for f in doc["frames"][1:]] == [None, None, None]
    assert doc["frames"][3]["reason"] == "unreadable frame"
    ann = sorted(p.name for p in (tmp_path / "ann").iterdir())
    assert ann == ["a_seen.png", "b_away.png", "c_black.png"]
    assert cv2.imread(str(tmp_path / "ann" / "a_seen.png")).shape == (480, 640, 3)


def test_detect_without_the_target_anywhere_exits_1(frames_dir):
    from offboard.commands import detect

    assert _run(detect, [str(frames_dir / "b_away.png")]) == 1


def test_detect_with_a_calibration_of_another_size_is_a_clear_error(frames_dir, tmp_path):
    from offboard.commands import detect

    cal = tmp_path / "hd.yaml"
    save_calibration(cal, CameraModel.from_fov(1280, 720, 90.0))
    with pytest.raises(ConfigError, match="640x480 but the calibration is for 1280x720"):
        _run(detect, [str(frames_dir / "a_seen.png"), "--calibration", str(cal)])


@pytest.mark.parametrize("spec", ["/nonexistent/folder", "/nonexistent/video.mp4", "rtsp://127.0.0.1:1/none"])
def test_sources_that_cannot_be_opened_raise_a_config_error(spec):
    with pytest.raises(FrameSourceError):
        open_frames(spec)


def test_an_empty_folder_and_a_camera_index_that_is_not_there(tmp_path):
    with pytest.raises(FrameSourceError, match="no images"):
        FolderSource(tmp_path)
    with pytest.raises(FrameSourceError, match="cannot open"):
        VideoSource("97", live=True)


def test_a_video_file_plays_in_order_and_stops(tmp_path):
    path = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    if not w.isOpened():
        pytest.skip("no video writer backend")
    r = target_renderer(CAM, TARGET)
    for k in range(5):
        w.write(cv2.cvtColor(r.render((0.02 * k, 0.0, -2.0), (1.0, 0, 0, 0)), cv2.COLOR_GRAY2BGR))
    w.release()
    got = list(open_frames(path))
    assert len(got) == 5 and [f.index for f in got] == list(range(5))
    assert math.isclose(got[1].t_capture_s, 1 / 30.0)
    # live: a reader thread keeps the newest frame, stamped on the clock minus the latency
    src = VideoSource(path, latency_s=0.1, clock=lambda: 50.0, live=True)
    src._thread.join(10.0)
    try:
        f = src.latest(50.0)
        assert src.stopped and f.index == 5 and f.t_capture_s == pytest.approx(49.9) and f.image.shape == (480, 640, 3)
    finally:
        src.close()


def _log(tmp_path, pos, q, n=50):
    truth = target_renderer(CAM, TARGET).true_bearings(target_points_ned(TARGET), pos, q)
    rng = np.random.default_rng(0)
    lines = [fmt.encode_other("hdr", {"format": fmt.FORMAT_NAME, "version": fmt.FORMAT_VERSION, "config": {}, "meta": {}})]
    for k in range(n):
        b = truth + rng.normal(0, 1e-3, truth.shape)
        b = tuple(tuple(float(x) for x in r / np.linalg.norm(r)) for r in b)
        lines.append(fmt.encode_observation(Observation(0.02 * k, q, (0, 0, 0), (0, 0, 0), b if k > 5 else None)))
    (tmp_path / "flight.jsonl").write_text("".join(lines))
    return tmp_path


def test_teach_on_a_log_gives_the_pose_it_was_taught_at(tmp_path):
    from offboard.commands import teach as cmd

    pos, q = (0.4, -0.3, -2.5), euler_to_quat(0.08, -0.05, 0.7)
    log = _log(tmp_path, pos, q)
    out = tmp_path / "desired.toml"
    assert _run(cmd, ["--log", str(log), "-o", str(out)]) == 0
    import tomllib

    d = tomllib.loads(out.read_text())["desired"]
    assert np.allclose(d["position_m"], pos, atol=0.01)
    R = np.array(__import__("offboard.frames", fromlist=["quat_to_rot"]).quat_to_rot(q)).reshape(3, 3)
    want = target_renderer(CAM, TARGET).true_bearings(target_points_ned(TARGET), pos, q) @ R.T
    assert np.allclose(d["bearings_ned"], want, atol=2e-3)
    # the position-only fragment loads into today's config
    frag = tmp_path / "pos.toml"
    assert _run(cmd, ["--log", str(log), "-o", str(frag), "--position-only"]) == 0
    assert np.allclose(load_config(frag).desired.position_m, pos, atol=0.01)


def test_teach_on_a_simulated_frame_at_a_tilted_pose(tmp_path, capsys):
    """The sim's camera: a frame rendered at the pose, taught with the attitude of that moment."""
    from offboard.commands import teach as cmd

    pos, rpy = (-0.3, 0.5, -2.2), (6.0, -4.0, 30.0)
    q = euler_to_quat(*(math.radians(a) for a in rpy))
    f = tmp_path / "frame.png"
    cv2.imwrite(str(f), target_renderer(CAM, TARGET).render(pos, q))
    assert _run(cmd, ["--image", str(f), "--attitude", ",".join(map(str, rpy))]) == 0
    import tomllib

    d = tomllib.loads(capsys.readouterr().out)["desired"]
    assert np.allclose(d["position_m"], pos, atol=0.01)


def test_teach_with_no_sighting_is_a_clear_error():
    with pytest.raises(ConfigError, match="no sample saw the target"):
        teach([Observation(0.0, (1.0, 0, 0, 0), (0, 0, 0), (0, 0, 0), None)], TARGET.points_m)


def test_a_folder_played_on_a_clock_then_its_last_frame_ages(frames_dir):
    src = FolderSource(frames_dir, fps=10.0)
    got = [src.latest(t) for t in (5.0, 5.05, 5.15, 5.31, 9.0)]
    assert [f.index for f in got] == [0, 0, 1, 3, 3]
    assert got[3].image is None and got[3].t_capture_s == pytest.approx(5.3)  # the corrupt one: no image, no raise
