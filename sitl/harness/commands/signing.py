"""`--signing-key FILE` of `sim` and `sitl`: the key for both ends of the wire.

The key file is read by the link's `offboard.link.signing.load_key` (32 raw bytes or 64 hex
characters, ConfigError naming the file). A link or SITL that cannot sign (the MAVSDK link)
says so (ConfigError, exit 2) instead of flying unsigned.
"""

from __future__ import annotations

import argparse
import inspect

from offboard.errors import ConfigError


def add_signing_argument(p: argparse.ArgumentParser, who: str) -> None:
    p.add_argument("--signing-key", metavar="FILE", default=None,
                   help=f"MAVLink 2 signing key (32 raw bytes or 64 hex characters): {who}")


def load_signing_key(path: str | None) -> bytes | None:
    """The 32-byte key from --signing-key, or None without one."""
    from offboard.link.signing import load_key

    return load_key(path) if path else None


def accepts(cls, name: str) -> bool:
    """Whether cls's constructor takes keyword `name` (this build's link / SITL can sign)."""
    try:
        return name in inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return False


def signing_kwargs(key: bytes | None, cls, what: str) -> dict:
    """{'signing_key': key} for cls, {} without a key; ConfigError when cls cannot sign."""
    if key is None:
        return {}
    if not accepts(cls, "signing_key"):
        raise ConfigError(f"--signing-key is not supported by the {what} of this build")
    return {"signing_key": key}
