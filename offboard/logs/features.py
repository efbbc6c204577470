"""Image features for logs that have none: a side file, or a virtual camera.

Both are callables obs -> obs with bearings_frd filled in (None when the target is not seen).

Side file (CSV, UTF-8): a header line `t_s,x0,y0,z0,x1,y1,z1,...` then one row per camera
frame: t_s on the log's clock (s), then the unit bearing (body FRD) of each configured target
point in order. An empty or `nan` field in a row means the target was not seen in that frame.
Lines starting with `#` are comments. Each observation takes the latest row at or before its
time, if that row is at most `max_age_s` old (safety.target_timeout_s by default).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import replace
from pathlib import Path

from offboard.errors import LogError
from offboard.types import Observation, Vec3
from offboard.vision.virtual import target_points_ned, virtual_bearings


class VirtualCamera:
    """Bearings of cfg.target.points_m around a target centre at target_ned_m (NED, m), from
    each observation's pos_ned_m and attitude, with the config's camera mount and FOV."""

    def __init__(self, cfg, target_ned_m: Vec3):
        self.points = target_points_ned(target_ned_m, cfg.target.points_m)
        self.fov_deg = cfg.camera.fov_deg
        self.mount = cfg.camera.mount_rpy_deg
        self.target_ned_m = tuple(target_ned_m)

    def __call__(self, obs: Observation) -> Observation:
        b = virtual_bearings(self.points, obs.pos_ned_m, obs.q_wxyz, self.fov_deg, self.mount)
        return replace(obs, bearings_frd=b)


class FeatureFile:
    """Bearings from a CSV side file (format in the module docstring)."""

    def __init__(self, path: str | Path, n_points: int, max_age_s: float):
        self.path = Path(path)
        self.max_age_s = float(max_age_s)
        try:
            lines = self.path.read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise LogError(f"cannot read feature file {self.path}: {getattr(exc, 'strerror', None) or exc}", 0) from None
        rows = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")]
        if not rows:
            raise LogError(f"{self.path}: empty feature file (expected a header t_s,x0,y0,z0,...)", 0)
        header = [h.strip() for h in rows[0][1].split(",")]
        want = 1 + 3 * n_points
        if header[0] != "t_s" or len(header) != want:
            raise LogError(f"{self.path} line {rows[0][0]}: header must be t_s then x,y,z for each of the "
                           f"config's {n_points} target points ({want} columns), got {len(header)}", 0)
        self.t: list[float] = []
        self.b: list[tuple[Vec3, ...] | None] = []
        for line_no, ln in rows[1:]:
            cells = [c.strip() for c in ln.split(",")]
            if len(cells) != want:
                raise LogError(f"{self.path} line {line_no}: {len(cells)} columns, the header has {want}", line_no)
            try:
                t = float(cells[0])
                vals = [float(c) if c else math.nan for c in cells[1:]]
            except ValueError as exc:
                raise LogError(f"{self.path} line {line_no}: not a number ({exc})", line_no) from None
            if not math.isfinite(t) or (self.t and t < self.t[-1]):
                raise LogError(f"{self.path} line {line_no}: t_s must be finite and non-decreasing", line_no)
            self.t.append(t)
            if all(math.isfinite(v) for v in vals):
                self.b.append(tuple((vals[3 * i], vals[3 * i + 1], vals[3 * i + 2]) for i in range(n_points)))
            else:
                self.b.append(None)

    def __call__(self, obs: Observation) -> Observation:
        i = bisect.bisect_right(self.t, obs.t_s) - 1
        if i < 0 or obs.t_s - self.t[i] > self.max_age_s:
            return replace(obs, bearings_frd=None)
        return replace(obs, bearings_frd=self.b[i])
