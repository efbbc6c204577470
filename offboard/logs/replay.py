"""Feed a recorded flight through a fresh controller, offline.

Own logs: an observation was stepped by the controller when a status with its time follows
it (before the next observation); the command with that time, if recorded, is what the
controller returned for it. Those observations are stepped again through
a fresh Controller built from the log's config (or another one), reset where the log says
(`r` records; without them: reset(obs) at the first stepped observation of each run of
stepped observations; the hover seed from the header's meta, else the first status), and the recomputed command and
status are compared with the recorded ones, float for float.

Other logs (.tlog, .ulg, .bin): every observation is stepped ("what would this law have
commanded"); the controller engages at the first one, with the log's hover thrust when it
has one. Image features come from the log, a side file, or a virtual camera.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from offboard.config import Config, config_from_dict, load_config
from offboard.control.controller import Controller
from offboard.errors import ConfigError
from offboard.logs.format import damage, same_float
from offboard.logs.series import FlightSeries
from offboard.safety.envelope import clamp_to_envelope, command_in_envelope
from offboard.types import Command, ControllerStatus, Observation

Progress = Callable[[int, int], None]  # (bytes consumed, total bytes)


@dataclass
class ReplayResult:
    """What a replay found. Counts are of observations / commands; times in seconds."""

    log: str
    kind: str
    samples: int = 0                 # observations read
    steps: int = 0                   # commands computed
    holds: int = 0                   # of which level-hold (target not seen, faults)
    in_envelope: int = 0             # computed commands finite and inside the limits
    commands_compared: int = 0
    mismatches: int = 0              # compared commands that differ in any field
    status_compared: int = 0
    status_mismatches: int = 0
    max_abs_difference: float = 0.0  # over compared command fields
    first_mismatch: dict | None = None
    resets: int = 0
    log_t0_s: float | None = None
    log_t1_s: float | None = None
    elapsed_s: float = 0.0
    log_error: dict | None = None
    series: FlightSeries | None = field(default=None, repr=False)

    def to_json(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k != "series"}
        d["samples_per_s"] = self.samples / self.elapsed_s if self.elapsed_s > 0 else None
        if not math.isfinite(d["max_abs_difference"]):
            d["max_abs_difference"] = repr(d["max_abs_difference"])
        return d

    @property
    def ok(self) -> bool:
        """No mismatch and no damage beyond a cut-off last record."""
        return self.mismatches == 0 and self.status_mismatches == 0 and (
            self.log_error is None or self.log_error.get("kind") == "truncated")


def resolve_config(source, config_path: str | None) -> Config:
    """--config wins; else the log's own config; else the defaults."""
    if config_path is not None:
        return load_config(config_path)
    if getattr(source, "config", None) is not None:
        try:
            return config_from_dict(source.config)
        except ConfigError as exc:
            raise ConfigError(f"the config recorded in {source.path} is not valid here ({exc}); pass --config") from None
    return load_config(None)


def _cmd_diff(a: Command, b: Command) -> float:
    """Largest |difference| over time, rates and thrust; inf when one is NaN and the other not."""
    m = 0.0
    for x, y in ((a.t_s, b.t_s), (a.thrust_norm, b.thrust_norm), *zip(a.rate_frd_rad_s, b.rate_frd_rad_s)):
        if not same_float(x, y):
            d = abs(x - y)
            m = max(m, d) if d == d else math.inf
    return m


def _status_same(a: ControllerStatus, b: ControllerStatus) -> bool:
    if not (same_float(a.L, b.L) and a.u_n == b.u_n and a.udot_n_s == b.udot_n_s and a.saturation == b.saturation
            and same_float(a.v_n_s2, b.v_n_s2)):
        return False
    return (a.delta1 == b.delta1 and a.delta2 == b.delta2 and a.delta3 == b.delta3 and a.delta4 == b.delta4
            and a.w_rad_s2 == b.w_rad_s2)


class _Replayer:
    def __init__(self, source, cfg: Config, features, collect: bool):
        self.src = source
        self.cfg = cfg
        self.features = features
        self.res = ReplayResult(log=str(source.path), kind=source.kind)
        self.series = FlightSeries() if collect else None
        self.ctrl: Controller | None = None
        self.limits = cfg.limits
        self.meta_hover = (source.meta or {}).get("hover_thrust_norm")

    # -- stepping ----------------------------------------------------------------------------
    def reset(self, hover: float | None, reset_obs: Observation | None, thrust_n: float | None) -> None:
        """Controller.reset as the runtime did it: on the same controller object (its thrust
        estimate carries over), constructed on first use with the hover seed given."""
        if self.ctrl is None:
            self.ctrl = Controller(self.cfg, hover)
        self.ctrl.reset(reset_obs, thrust_n)
        self.res.resets += 1

    def step(self, obs: Observation) -> tuple[Command, ControllerStatus]:
        cmd, st = self.ctrl.step(obs)  # type: ignore[union-attr]
        # the runtime's last gate before the wire: what a log records is what was sent
        cmd = clamp_to_envelope(cmd, obs, self.limits, self.ctrl.estimator.hover_norm)[0]  # type: ignore[union-attr]
        r = self.res
        r.steps += 1
        if st.extra.get("fault"):
            r.holds += 1
        if command_in_envelope(cmd, self.limits):
            r.in_envelope += 1
        if self.series is not None:
            self.series.add_status(st)
            self.series.add_command(cmd)
        return cmd, st

    def observe(self, obs: Observation) -> Observation:
        if self.features is not None:
            obs = self.features(obs)
        r = self.res
        r.samples += 1
        if r.log_t0_s is None:
            r.log_t0_s = obs.t_s
        r.log_t1_s = obs.t_s
        if self.series is not None:
            self.series.add_obs(obs)
        return obs

    def event(self, kind: str, fields: list) -> None:
        if self.series is not None:
            self.series.add_event(kind, fields)

    # -- foreign logs ----------------------------------------------------------------------
    def run_foreign(self, progress: Progress | None) -> None:
        size = max(1, self.src.size_bytes)
        k = 0
        for kind, payload in self.src.events():
            if kind == "o":
                obs = self.observe(payload)
                if self.ctrl is None:
                    self.reset(self.src.meta.get("hover_thrust_norm"), obs, None)
                self.step(obs)
                k += 1
                if progress is not None and not k & 1023:
                    progress(self.src.position, size)
            elif kind in ("tr", "fs"):
                self.event(kind, payload)

    # -- own logs --------------------------------------------------------------------------
    def run_own(self, progress: Progress | None) -> None:
        size = max(1, self.src.size_bytes)
        have_resets = None  # decided lazily: does the log carry 'r' records at all?
        # the open group: an observation and what was recorded for it
        g_obs: Observation | None = None
        g_st: ControllerStatus | None = None
        g_cmd: Command | None = None
        recent: dict[float, Observation] = {}  # t -> observation, for 'r' records naming one
        pending_reset: list | None = None
        pending_seed: list | None = None
        prev_stepped = False
        res = self.res
        k = 0

        def close_group() -> None:
            nonlocal g_obs, g_st, g_cmd, prev_stepped, pending_reset, pending_seed
            if g_obs is None:
                return
            stepped = g_st is not None  # only Controller.step makes a status
            if stepped:
                if pending_reset is not None:
                    t_r, hover, thrust_n = pending_reset
                    self.reset(hover, recent.get(t_r) if t_r is not None else None, thrust_n)
                    pending_reset = None
                elif self.ctrl is None or (not have_resets and not prev_stepped):
                    # no reset records: assume reset(obs) right before the first step of a run
                    self.reset(self.meta_hover if self.meta_hover is not None else g_st.hover_thrust_norm, g_obs, None)
                if pending_seed is not None:
                    self.ctrl.set_hover_seed(pending_seed[1])  # type: ignore[union-attr]
                    pending_seed = None
                cmd, st = self.step(g_obs)
                if g_cmd is not None:
                    res.commands_compared += 1
                    d = _cmd_diff(cmd, g_cmd)
                    if d != 0.0 or not same_float(cmd.thrust_norm, g_cmd.thrust_norm):
                        res.mismatches += 1
                        if res.first_mismatch is None:
                            res.first_mismatch = {"t_s": g_obs.t_s, "recorded": _cmd_json(g_cmd),
                                                  "recomputed": _cmd_json(cmd)}
                    if d > res.max_abs_difference:
                        res.max_abs_difference = d
                if g_st is not None:
                    res.status_compared += 1
                    if not _status_same(st, g_st):
                        res.status_mismatches += 1
            prev_stepped = stepped
            g_obs = g_st = g_cmd = None

        for kind, payload in self.src.events():
            if kind == "o":
                close_group()
                g_obs = self.observe(payload)
                recent[g_obs.t_s] = g_obs
                if len(recent) > 64:
                    recent.pop(next(iter(recent)))
                k += 1
                if progress is not None and not k & 1023:
                    progress(self.src.position, size)
            elif kind == "s":
                if g_obs is not None and payload.t_s == g_obs.t_s and g_st is None:
                    g_st = payload
            elif kind == "c":
                if g_obs is not None and payload.t_s == g_obs.t_s and g_cmd is None:
                    g_cmd = payload
            elif kind in ("r", "hs"):
                have_resets = True if kind == "r" else have_resets
                # a reset after this observation's step belongs to the next one
                if g_st is not None:
                    close_group()
                if kind == "r":
                    pending_reset = list(payload)
                else:
                    pending_seed = list(payload)
            elif kind in ("tr", "fs"):
                self.event(kind, payload)
        close_group()


def _cmd_json(c: Command) -> dict:
    return {"t_s": c.t_s, "rate_frd_rad_s": list(c.rate_frd_rad_s), "thrust_norm": c.thrust_norm}


def replay(source, cfg: Config, features=None, collect: bool = False,
           progress: Progress | None = None) -> ReplayResult:
    """Replay an opened log (open_log) through a fresh controller for cfg.

    features: None (use the log's own bearings) or a callable obs -> obs (VirtualCamera,
    FeatureFile). collect: also gather a FlightSeries for plots (slower)."""
    r = _Replayer(source, cfg, features, collect)
    t0 = time.perf_counter()
    if source.kind == "offboard":
        r.run_own(progress)
    else:
        r.run_foreign(progress)
    r.res.elapsed_s = time.perf_counter() - t0
    if progress is not None:
        progress(source.size_bytes, max(1, source.size_bytes))
    r.res.log_error = damage(getattr(source, "error", None))
    if r.series is not None:
        s = r.series
        meta = source.meta or {}
        tgt = getattr(features, "target_ned_m", None) or meta.get("target_ned_m")
        s.target_ned_m = tuple(tgt) if tgt is not None else None
        s.desired_rel_m = tuple(cfg.desired.position_m)
        s.mount_rpy_deg = tuple(cfg.camera.mount_rpy_deg)
        # event clocks: own logs of format version 1 mixed them; the autopilots' logs do not
        header = getattr(source, "header", None) or {}
        s.legacy_clocks = source.kind == "offboard" and int(header.get("version", 1)) < 2
        s.finish()
        r.res.series = s
    return r.res
