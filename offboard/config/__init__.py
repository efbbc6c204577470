"""Typed configuration: the parameter schema (schema.py), its validation (validation.py) and
the TOML layering of defaults, autopilot presets and the user's file (layering.py).

Public names stay importable from here: Config, load_config, config_from_dict, toml_value,
describe, DEFAULT_TOML, PRESETS_DIR, AUTOPILOTS, SECTIONS and the section classes.
"""

from offboard.config.layering import AUTOPILOTS, DEFAULT_TOML, PRESETS_DIR, describe, load_config, toml_value
from offboard.config.schema import (P, SECTIONS, Camera, Config, Control, Desired, Estimator, Gains, Land,
                                    Limits, Safety, Target, Vehicle)
from offboard.config.validation import config_from_dict

__all__ = ["AUTOPILOTS", "DEFAULT_TOML", "PRESETS_DIR", "P", "SECTIONS", "Camera", "Config", "Control",
           "Desired", "Estimator", "Gains", "Land", "Limits", "Safety", "Target", "Vehicle", "config_from_dict",
           "describe", "load_config", "toml_value"]
