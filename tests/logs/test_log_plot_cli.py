"""The plot (read back, non-trivial), the replay command's JSON, the virtual camera."""

import json
import math

import numpy as np
import pytest

from offboard.cli import main
from offboard.frames import euler_to_quat
from offboard.logs.plot import plot_log
from offboard.vision.virtual import image_coordinates, virtual_bearings

pytestmark = pytest.mark.unit  # files and the controller only: no SITL, no sockets


def _png_stats(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(str(path))
    rgb = (img[..., :3] * 255).astype(np.uint8).reshape(-1, 3)
    colours = np.unique(rgb, axis=0)
    non_white = np.mean(np.any(rgb < 245, axis=1))
    return img.shape, len(colours), non_white


def test_plot_of_an_own_log_is_a_real_picture(flight, tmp_path):
    out = plot_log(flight[0], tmp_path / "p.png")
    shape, colours, ink = _png_stats(out)
    assert shape[0] > 600 and shape[1] > 900
    assert colours > 200  # lines of several colours, anti-aliased, the red failsafe line
    assert 0.03 < ink < 0.6  # drawn on, not blank and not a solid block
    assert out.stat().st_size < 300_000


def test_plot_command_on_a_ulg_with_a_virtual_target(px4_ulg, tmp_path, capsys):
    assert main(["plot", str(px4_ulg), "--target-ned", "0,0,0", "-o", str(tmp_path / "u.png")]) == 0
    shape, colours, ink = _png_stats(tmp_path / "u.png")
    assert colours > 200 and ink > 0.03


def test_replay_json_holds_the_comparison(flight, tmp_path):
    assert main(["replay", str(flight[0]), "--json", str(tmp_path / "r.json"), "--quiet"]) == 0
    out = json.loads((tmp_path / "r.json").read_text())
    assert out["samples"] == flight[1]["ticks"] and out["commands_compared"] == flight[1]["steps"]
    assert out["mismatches"] == 0 and out["max_abs_difference"] == 0.0 and out["log_error"] is None


def test_replay_with_a_feature_side_file(flight, tmp_path):
    from offboard.logs.reader import OwnLog

    own = [p for k, p in OwnLog(flight[0]).events() if k == "o"]
    rows = ["t_s," + ",".join(f"x{i},y{i},z{i}" for i in range(4))]
    for o in own:
        rows.append(f"{o.t_s!r}," + (",".join(repr(c) for b in o.bearings_frd for c in b) if o.bearings_frd
                                     else ",".join([""] * 12)))
    (tmp_path / "f.csv").write_text("\n".join(rows) + "\n")
    # the tlog has no features: the side file provides the recorded ones
    assert main(["replay", str(flight[0] / "mavlink.tlog"), "--features", str(tmp_path / "f.csv"),
                 "--json", str(tmp_path / "r.json"), "--quiet"]) == 0
    out = json.loads((tmp_path / "r.json").read_text())
    assert out["steps"] > 900 and 40 < out["holds"] < 100  # the 0.7 s loss in the recorded flight
    (tmp_path / "bad.csv").write_text("t_s,x0\n1,2\n")
    assert main(["replay", str(flight[0] / "mavlink.tlog"), "--features", str(tmp_path / "bad.csv")]) == 2


def test_virtual_camera_geometry():
    pts = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    level = euler_to_quat(0.0, 0.0, 0.0)
    b = virtual_bearings(pts, (0.0, 0.0, -2.0), level, 120.0)
    assert b[0] == pytest.approx((0.0, 0.0, 1.0))
    assert b[1] == pytest.approx((1 / math.sqrt(5), 0.0, 2 / math.sqrt(5)))
    # yawed 90 deg right: north is now on the body's left (-y)
    b = virtual_bearings(pts, (0.0, 0.0, -2.0), euler_to_quat(0.0, 0.0, math.pi / 2), 120.0)
    assert b[1] == pytest.approx((0.0, -1 / math.sqrt(5), 2 / math.sqrt(5)), abs=1e-12)
    # a narrow field of view loses the off-axis point; behind the camera nothing is seen
    assert virtual_bearings(pts, (0.0, 0.0, -2.0), level, 40.0) is None
    assert virtual_bearings(pts, (0.0, 0.0, 2.0), level, 120.0) is None
    assert virtual_bearings(pts, None, level, 120.0) is None
    # a camera pitched up 90 deg on its mount looks forward: a point ahead is on its axis
    fwd = virtual_bearings(((5.0, 0.0, -2.0),), (0.0, 0.0, -2.0), level, 20.0, (0.0, 90.0, 0.0))
    assert fwd[0] == pytest.approx((1.0, 0.0, 0.0))
    assert image_coordinates(fwd[0], (0.0, 90.0, 0.0)) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert image_coordinates((0.6, 0.0, 0.8)) == pytest.approx((0.75, 0.0))
