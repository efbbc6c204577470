"""Typed configuration: one TOML file, every parameter declared once with unit, range, doc.

Sections: vehicle, target, desired, gains, limits, control, camera, safety. Unknown keys,
wrong types and out-of-range values raise ConfigError naming the key (`gains.k2`). The
defaults are the values in offboard/default.toml, which documents each parameter; a test
keeps the two identical.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from offboard.errors import ConfigError, GeometryError


def P(default, unit: str, doc: str, lo=None, hi=None, choices=None, length=None):
    """Declare a parameter: default, unit, one-line doc, inclusive range or choices."""
    meta = {"unit": unit, "doc": doc, "lo": lo, "hi": hi, "choices": choices, "length": length}
    if isinstance(default, (list, tuple)):
        return field(default_factory=lambda d=default: tuple(tuple(x) if isinstance(x, (list, tuple)) else x for x in d), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Vehicle:
    mass_kg: float = P(1.0, "kg", "vehicle mass (the law's m)", 0.01, 500.0)
    hover_thrust_norm: float = P(0.5, "0..1", "fallback hover throttle when the autopilot reports none", 0.05, 0.95)


@dataclass(frozen=True)
class Target:
    points_m: tuple = P(((0.5, 0.5, 0.0), (0.5, -0.5, 0.0), (-0.5, -0.5, 0.0), (-0.5, 0.5, 0.0)),
                        "m, NED", "target points relative to the target centre")
    weights: tuple = P((), "-", "centroid weights alpha_i >= 0 (empty: all 1)")


@dataclass(frozen=True)
class Desired:
    position_m: tuple = P((0.0, 0.0, -2.0), "m, NED", "desired camera position relative to the target centre", length=3)


@dataclass(frozen=True)
class Gains:
    k1: float = P(1.0, "N s/m", "backstepping gain k1 (position error)", 1e-3, 1e3)
    k2: float = P(2.5, "1/m", "backstepping gain k2 (velocity), Theorem 1: k2 > lam_max", 1e-3, 1e4)
    k3: float = P(16.0, "-", "backstepping gain k3 (force)", 1e-3, 1e5)
    k4: float = P(20.0, "-", "backstepping gain k4 (force rate)", 1e-3, 1e5)
    k_yaw: float = P(1.0, "1/s", "yaw-rate damping: w3 = -k_yaw * yawspeed", 0.0, 100.0)
    feature: str = P("centroid", "-", "centroid (the paper) or conditioned (depth-weighted, see README)",
                     choices=("centroid", "conditioned"))
    depth_gain: float = P(1.0, "-", "conditioned feature: gain on the NED down component of delta1", 1.0, 100.0)
    depth_min_m: float = P(1.9, "m", "smallest range to the target points (bounds lam_max)", 0.05, 1e3)
    depth_max_m: float = P(2.5, "m", "largest range to the target points (bounds lam_min)", 0.05, 1e3)
    view_cone_deg: float = P(15.0, "deg", "largest angle of the camera off the target's vertical (Q bounds)", 0.0, 80.0)


@dataclass(frozen=True)
class Limits:
    max_rate_rad_s: float = P(2.0, "rad/s", "roll/pitch rate setpoint limit", 0.05, 20.0)
    max_yaw_rate_rad_s: float = P(1.0, "rad/s", "yaw rate setpoint limit", 0.0, 20.0)
    thrust_min_norm: float = P(0.08, "0..1", "lowest normalised thrust sent", 0.0, 1.0)
    thrust_max_norm: float = P(0.9, "0..1", "highest normalised thrust sent", 0.0, 1.0)
    max_tilt_deg: float = P(35.0, "deg", "tilt beyond which rates that tilt further are cut", 1.0, 89.0)
    tilt_time_s: float = P(0.1, "s", "approach to the tilt limit: tilting speed <= (max - tilt) / this (0: hard cut)", 0.0, 5.0)
    max_thrust_rate_n_s: float = P(50.0, "N/s", "limit on the dynamic-extension udot", 0.01, 1e4)


@dataclass(frozen=True)
class Control:
    rate_hz: float = P(100.0, "Hz", "setpoint rate", 1.0, 1000.0)
    rate_mapping: str = P("lead", "-", "lead: Omega_sp = Omega + lead_s w; integrate: Omega_sp += w dt",
                          choices=("lead", "integrate"))
    lead_s: float = P(0.05, "s", "lead time of the lead mapping (about the inner loop's time constant)", 0.0, 2.0)
    inner_t50_s: float = P(0.0347, "s", "measured rate-step response of the autopilot: time to 50% (time-scale check)", 1e-4, 5.0)
    inner_t90_s: float = P(0.1151, "s", "... and time to 90% (defaults: a 50 ms first-order loop)", 1e-4, 5.0)
    rate_filter_hz: float = P(0.0, "Hz", "first-order low-pass on measured body rates before the law (0: off)", 0.0, 500.0)
    max_dt_s: float = P(0.1, "s", "longest step the controller integrates over (longer gaps are clipped)", 1e-4, 1.0)


@dataclass(frozen=True)
class Estimator:
    imu: bool = P(True, "-", "estimate hover throttle and thrust slope from the accelerometer")
    adaptive: bool = P(True, "-", "adaptive-backstepping hover correction from the servo errors")
    gamma: float = P(2.0, "N^2/s", "adaptive gain (offboard/control/ESTIMATOR.md)", 0.0, 100.0)
    motor_tau_s: float = P(0.03, "s", "lag from throttle sent to thrust, for the IMU estimator", 0.0, 1.0)
    accel_noise_m_s2: float = P(5.0, "m/s^2", "accelerometer noise the IMU estimator assumes (1 sigma)", 1e-4, 50.0)
    slope_m_s2: float = P(0.0, "m/s^2", "seed of the thrust slope per unit throttle (0: g / hover)", 0.0, 200.0)


@dataclass(frozen=True)
class Camera:
    mount_rpy_deg: tuple = P((0.0, 0.0, 0.0), "deg", "camera->body rotation (roll, pitch, yaw); zero = optical axis along body +z (down)", length=3)
    fov_deg: float = P(150.0, "deg", "full field of view (cone) of the camera (wide-angle lens)", 1.0, 360.0)
    noise_rad: float = P(0.0, "rad", "simulated bearing noise (1 sigma)", 0.0, 0.5)


@dataclass(frozen=True)
class Safety:
    target_timeout_s: float = P(0.5, "s", "target not seen for this long -> hold", 0.01, 60.0)
    telemetry_timeout_s: float = P(0.3, "s", "telemetry older than this -> hold", 0.01, 60.0)
    link_timeout_s: float = P(1.5, "s", "no MAVLink traffic for this long -> stop sending; the autopilot's failsafe takes over", 0.05, 60.0)


SECTIONS: dict[str, type] = {
    "vehicle": Vehicle, "target": Target, "desired": Desired, "gains": Gains,
    "limits": Limits, "control": Control, "estimator": Estimator, "camera": Camera, "safety": Safety,
}


@dataclass(frozen=True)
class Config:
    vehicle: Vehicle = field(default_factory=Vehicle)
    target: Target = field(default_factory=Target)
    desired: Desired = field(default_factory=Desired)
    gains: Gains = field(default_factory=Gains)
    limits: Limits = field(default_factory=Limits)
    control: Control = field(default_factory=Control)
    estimator: Estimator = field(default_factory=Estimator)
    camera: Camera = field(default_factory=Camera)
    safety: Safety = field(default_factory=Safety)

    @property
    def weights(self) -> tuple[float, ...]:
        w = self.target.weights
        return tuple(float(x) for x in w) if w else (1.0,) * len(self.target.points_m)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain dict (lists for tuples), the inverse of config_from_dict."""
        def plain(v):
            return [plain(x) for x in v] if isinstance(v, tuple) else v
        return {name: {f.name: plain(getattr(getattr(self, name), f.name)) for f in fields(cls)}
                for name, cls in SECTIONS.items()}

    def replace(self, **sections: dict[str, Any]) -> "Config":
        """A copy with some keys changed, validated: cfg.replace(gains={"k1": 2.0})."""
        d = self.to_dict()
        for sec, vals in sections.items():
            if sec not in d:
                raise ConfigError(f"unknown section [{sec}]")
            d[sec].update(vals)
        return config_from_dict(d)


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
    from offboard.control.features import desired_bearings_ned, validate_target

    g, lim = cfg.gains, cfg.limits
    if g.depth_min_m > g.depth_max_m:
        raise ConfigError(f"gains.depth_min_m = {g.depth_min_m:g} exceeds gains.depth_max_m = {g.depth_max_m:g}")
    if cfg.control.inner_t90_s <= cfg.control.inner_t50_s:
        raise ConfigError("control.inner_t90_s must exceed control.inner_t50_s")
    if lim.thrust_min_norm >= lim.thrust_max_norm:
        raise ConfigError("limits.thrust_min_norm must be below limits.thrust_max_norm")
    try:
        validate_target(cfg.target.points_m, cfg.weights)
        desired_bearings_ned(cfg.target.points_m, cfg.desired.position_m)
    except GeometryError as exc:
        key = "target.weights" if "weight" in str(exc) else "target.points_m"
        raise ConfigError(f"{key}: {exc}") from None


DEFAULT_TOML = Path(__file__).with_name("default.toml")
PRESETS_DIR = Path(__file__).with_name("presets")
AUTOPILOTS = ("px4", "ardupilot")


def _read_toml(p: Path) -> dict[str, Any]:
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read config {p}: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


def _overlay(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for sec, vals in top.items():
        if isinstance(vals, dict) and isinstance(out.get(sec), dict):
            out[sec].update(vals)
        else:
            out[sec] = vals
    return out


def load_config(path: str | Path | None = None, autopilot: str | None = None) -> Config:
    """The resolved config: defaults (offboard/default.toml), then the autopilot's preset
    (offboard/presets/<autopilot>.toml: gains and inner-loop response measured on that
    autopilot), then the user's file. Each layer names only what it changes."""
    data = _read_toml(DEFAULT_TOML)
    if autopilot is not None:
        if autopilot not in AUTOPILOTS:
            raise ConfigError(f"unknown autopilot {autopilot!r} (known: {', '.join(AUTOPILOTS)})")
        data = _overlay(data, _read_toml(PRESETS_DIR / f"{autopilot}.toml"))
    if path is not None:
        data = _overlay(data, _read_toml(Path(path)))
    return config_from_dict(data)


def describe() -> str:
    """A TOML rendering of every parameter with its unit, range and doc (the default config)."""
    lines = []
    for name, cls in SECTIONS.items():
        lines.append(f"[{name}]")
        for f in fields(cls):
            m = f.metadata
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            rng = f" [{m['lo']:g} .. {m['hi']:g}]" if m["lo"] is not None else ""
            ch = f" ({' | '.join(m['choices'])})" if m["choices"] else ""
            lines.append(f"# {m['doc']}; {m['unit']}{rng}{ch}")
            lines.append(f"{f.name} = {toml_value(default)}")
        lines.append("")
    return "\n".join(lines)


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(v)
