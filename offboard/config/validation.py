"""Validation of user input against the schema: types, ranges, choices and cross-checks.

Unknown keys, wrong types and out-of-range values raise ConfigError naming the key
(`gains.k2`); impossible geometry raises ConfigError naming the key it comes from.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import fields
from typing import Any

from offboard.config.schema import SECTIONS, Config
from offboard.control.features import ROLE_DESIRED, ROLE_POINTS, ROLE_WEIGHTS, validate_view
from offboard.errors import ConfigError, GeometryError

# the config key each geometry problem comes from
GEOMETRY_KEYS = {ROLE_POINTS: "target.points_m", ROLE_WEIGHTS: "target.weights", ROLE_DESIRED: "desired.position_m"}


def _coerce(key: str, f: dataclasses.Field, value: Any) -> Any:
    meta = f.metadata
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} must be a number ({meta['unit']}), got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{key} must be finite, got {value!r}")
        lo, hi = meta["lo"], meta["hi"]
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ConfigError(f"{key} = {value:g} is out of range [{lo:g}, {hi:g}] {meta['unit']}")
        return value
    if isinstance(default, str):
        if not isinstance(value, str) or (meta["choices"] and value not in meta["choices"]):
            raise ConfigError(f"{key} must be one of {', '.join(meta['choices'])}, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} must be a list, got {value!r}")
        out = []
        for i, x in enumerate(value):
            if isinstance(x, (list, tuple)):
                if len(x) != 3 or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in x):
                    raise ConfigError(f"{key}[{i}] must be a finite [x, y, z] in {meta['unit']}, got {x!r}")
                out.append(tuple(float(c) for c in x))
            elif isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x):
                out.append(float(x))
            else:
                raise ConfigError(f"{key}[{i}] must be a finite number, got {x!r}")
        if meta["length"] is not None and len(out) != meta["length"]:
            raise ConfigError(f"{key} must have {meta['length']} elements, got {len(out)}")
        return tuple(out)
    raise ConfigError(f"{key}: unsupported type")  # pragma: no cover - declarations are ours


def config_from_dict(data: dict[str, Any]) -> Config:
    """Validate a nested dict (as parsed from TOML). Missing keys take their defaults."""
    if not isinstance(data, dict):
        raise ConfigError("config must be a table of sections")
    sections = {}
    for name, vals in data.items():
        if name not in SECTIONS:
            raise ConfigError(f"unknown section [{name}] (known: {', '.join(SECTIONS)})")
        if not isinstance(vals, dict):
            raise ConfigError(f"[{name}] must be a table")
        cls = SECTIONS[name]
        known = {f.name: f for f in fields(cls)}
        kwargs = {}
        for key, value in vals.items():
            if key not in known:
                raise ConfigError(f"unknown key {name}.{key} (known: {', '.join(known)})")
            kwargs[key] = _coerce(f"{name}.{key}", known[key], value)
        sections[name] = cls(**kwargs)
    cfg = Config(**sections)
    _cross_checks(cfg)
    return cfg


def _cross_checks(cfg: Config) -> None:
    g, lim = cfg.gains, cfg.limits
    if g.depth_min_m > g.depth_max_m:
        raise ConfigError(f"gains.depth_min_m = {g.depth_min_m:g} exceeds gains.depth_max_m = {g.depth_max_m:g}")
    c = cfg.control
    if c.inner_t90_s <= c.inner_t50_s:
        raise ConfigError("control.inner_t90_s must exceed control.inner_t50_s")
    n = len(c.inner_freq_hz)
    for key, vals in (("control.inner_gain", c.inner_gain), ("control.inner_phase_deg", c.inner_phase_deg)):
        if len(vals) != n or any(isinstance(v, tuple) for v in vals):
            raise ConfigError(f"{key} must have one number per control.inner_freq_hz entry ({n}), got {len(vals)}")
    if any(isinstance(f, tuple) for f in c.inner_freq_hz) or any(f <= 0.0 for f in c.inner_freq_hz) \
            or any(b <= a for a, b in zip(c.inner_freq_hz, c.inner_freq_hz[1:])):
        raise ConfigError("control.inner_freq_hz must be positive frequencies in ascending order")
    if any(v <= 0.0 for v in c.inner_gain):
        raise ConfigError("control.inner_gain must be positive")
    if lim.thrust_min_norm >= lim.thrust_max_norm:
        raise ConfigError("limits.thrust_min_norm must be below limits.thrust_max_norm")
    ld = cfg.land
    if ld.min_speed_m_s > ld.max_speed_m_s:
        raise ConfigError(f"land.min_speed_m_s = {ld.min_speed_m_s:g} exceeds land.max_speed_m_s = {ld.max_speed_m_s:g}")
    if not ld.end_height_m < ld.rest_height_m:
        raise ConfigError(f"land.end_height_m = {ld.end_height_m:g} must be below land.rest_height_m = {ld.rest_height_m:g}")
    tp = cfg.target_params()
    try:
        validate_view(tp.points_ned_m, tp.weights, tp.desired_pos_ned_m, tp.optical_axis_ned, tp.fov_deg)
    except GeometryError as exc:
        key = GEOMETRY_KEYS.get(getattr(exc, "role", ""), "target.points_m")
        raise ConfigError(f"{key}: {exc}") from None
