"""The TOML layering: defaults (offboard/default.toml), then the autopilot's preset
(offboard/presets/<autopilot>.toml), then the user's --config; and the TOML rendering of the
schema that default.toml is generated from."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import Any

from offboard.config.schema import SECTIONS, Config
from offboard.config.validation import config_from_dict
from offboard.errors import ConfigError

_PACKAGE_DIR = Path(__file__).resolve().parent.parent  # offboard/: the data files stay where they were
DEFAULT_TOML = _PACKAGE_DIR / "default.toml"
PRESETS_DIR = _PACKAGE_DIR / "presets"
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
