import math

import pytest

from offboard.config import DEFAULT_TOML, config_from_dict, describe, load_config
from offboard.errors import ConfigError

pytestmark = pytest.mark.unit


def test_default_toml_documents_exactly_the_defaults():
    text = DEFAULT_TOML.read_text()
    assert describe() in text
    assert load_config() == config_from_dict({})


@pytest.mark.parametrize("data, match", [
    ({"gains": {"k9": 1.0}}, r"unknown key gains\.k9"),
    ({"gainz": {}}, r"unknown section \[gainz\]"),
    ({"vehicle": {"mass_kg": -1.0}}, r"vehicle\.mass_kg = -1 is out of range"),
    ({"vehicle": {"mass_kg": "heavy"}}, r"vehicle\.mass_kg must be a number"),
    ({"gains": {"k2": math.nan}}, r"gains\.k2 must be finite"),
    ({"gains": {"k2": math.inf}}, r"gains\.k2 must be finite"),
    ({"gains": {"feature": "fancy"}}, r"gains\.feature must be one of centroid, conditioned"),
    ({"target": {"points_m": []}}, r"target\.points_m: target has no points"),
    ({"target": {"points_m": [[0, 0, 0], [0, 0, 0]]}}, r"target\.points_m: target points 0 and 1 coincide"),
    ({"target": {"points_m": [[0, 0, math.nan]]}}, r"target\.points_m\[0\] must be a finite"),
    ({"target": {"points_m": [[0, 0]]}}, r"target\.points_m\[0\] must be a finite \[x, y, z\]"),
    ({"target": {"weights": [0, 0, 0, 0]}}, r"target\.weights: .*all zero"),
    ({"target": {"weights": [1, 1]}}, r"target\.weights: 2 weights for 4 target points"),
    ({"desired": {"position_m": [0.5, 0.5, 0.0]}}, r"desired\.position_m: .*lies in the target plane"),
    ({"desired": {"position_m": [0.0, 0.0, 2.0]}}, r"desired\.position_m: .*invisible side of the target plane"),
    ({"desired": {"position_m": [0.0, 0.0, math.nan]}}, r"desired\.position_m\[2\] must be a finite number"),
    ({"desired": {"position_m": [0.0, 0.0, -2.0]}, "camera": {"fov_deg": 30.0}},
     r"desired\.position_m: target point 0 is 19 deg off the optical axis .*field of view \(30 deg\)"),
    ({"desired": {"position_m": [4.0, 0.0, -1.0]}}, r"desired\.position_m: target point .* outside the camera's field of view"),
    ({"target": {"points_m": [[0, 0, 0]]}}, r"target\.points_m: every target point lies on one line of sight"),
    ({"target": {"points_m": [[0, 0, 0], [0, 0, 0.5]]}}, r"target\.points_m: every target point lies on one line of sight"),
    ({"target": {"points_m": [[0, 0, 0], [0, 0, 1e-9]]}}, r"target\.points_m: target points 0 and 1 coincide"),
    ({"target": {"points_m": [[0, 0, math.inf]]}}, r"target\.points_m\[0\] must be a finite"),
    ({"target": {"weights": [1, 1, 1, math.nan]}}, r"target\.weights\[3\] must be a finite number"),
    ({"gains": {"depth_min_m": 3.0, "depth_max_m": 2.0}}, r"depth_min_m = 3 exceeds"),
    ({"limits": {"thrust_min_norm": 0.9, "thrust_max_norm": 0.5}}, r"thrust_min_norm must be below"),
])
def test_bad_config_names_the_key(data, match):
    with pytest.raises(ConfigError, match=match):
        config_from_dict(data)


def test_bad_toml_and_missing_file(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[gains\nk1 = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(p)
    with pytest.raises(ConfigError, match="cannot read config"):
        load_config(tmp_path / "missing.toml")


def test_round_trip_and_replace():
    cfg = load_config()
    assert config_from_dict(cfg.to_dict()) == cfg
    c2 = cfg.replace(gains={"k1": 2.0})
    assert c2.gains.k1 == 2.0 and cfg.gains.k1 == 1.0
    with pytest.raises(ConfigError, match="gains.k1"):
        cfg.replace(gains={"k1": -3.0})


def test_valid_unusual_geometry_is_accepted():
    # collinear points off the line of sight still give a definite Q
    config_from_dict({"target": {"points_m": [[-0.5, 0, 0], [0.5, 0, 0]]}})
    # a target on a wall seen by a forward camera (mount pitched up 90 deg: optical axis north)
    cfg = config_from_dict({"target": {"points_m": [[0, 0.5, 0.5], [0, -0.5, 0.5], [0, -0.5, -0.5], [0, 0.5, -0.5]]},
                            "desired": {"position_m": [-2.0, 0.0, 0.0]}, "camera": {"mount_rpy_deg": [0, 90, 0]}})
    assert cfg.target_params().optical_axis_ned[0] > 0.99
    # ... and from behind the wall it is refused
    with pytest.raises(ConfigError, match=r"desired\.position_m: .*invisible side"):
        cfg.replace(desired={"position_m": [2.0, 0.0, 0.0]})
