"""The real SITLs' recordings the flavours are held to: where they are and how a test reads one.

They live in the team's shared folder beside the repository's clone (`<clone>/../shared`, as CI
lays it out); OFFBOARD_REAL_SITL_LOGS names another place (a checkout elsewhere)."""

from __future__ import annotations

import lzma
import os
import shutil
from pathlib import Path

import pytest

REAL_SITL = Path(os.environ.get("OFFBOARD_REAL_SITL_LOGS")
                 or Path(__file__).resolve().parents[1] / ".." / "shared" / "logs" / "real-sitl")


def require_recordings() -> None:
    """Skip, saying why, where the recordings are not beside this clone."""
    if not REAL_SITL.is_dir():
        pytest.skip(f"the real SITLs' recordings are not beside this clone ({REAL_SITL} is absent)")


def real_tlog(name: str, tmp_dir: Path) -> Path:
    """The recording `name` (.tlog.xz in REAL_SITL, suffix optional) decompressed into tmp_dir, once."""
    name = name.removesuffix(".xz").removesuffix(".tlog")
    out = tmp_dir / f"{name}.tlog"
    if not out.exists():
        with lzma.open(REAL_SITL / f"{name}.tlog.xz") as src, open(out, "wb") as dst:
            shutil.copyfileobj(src, dst, 1 << 20)
    return out
