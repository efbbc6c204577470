import math

import pytest

from offboard.config import DEFAULT_TOML, config_from_dict, describe, load_config
from offboard.errors import ConfigError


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
    ({"desired": {"position_m": [0.5, 0.5, 0.0]}}, r"target\.points_m: .*zero range"),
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
