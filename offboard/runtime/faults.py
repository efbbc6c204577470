"""Injected faults: the `--fault KIND@T[:DUR]` grammar, their designed outcomes, and the
injector the runner calls once per tick.

A fault's designed outcome depends on its duration: one shorter than the safety timeout that
watches it is ridden through (the servo goes on and converges), a longer one trips the
failsafe. Near the timeout (within RIDE_MARGIN_S) either is correct: detection has the
granularity of the telemetry and the control tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from offboard.errors import ConfigError

# fault kind -> the mission outcome that is its designed safe state when it trips
FAULT_OUTCOMES = {
    "target-loss": "hold:target-lost",
    "telemetry-loss": "hold:telemetry-stale",
    "nan-telemetry": "hold:telemetry-stale",
    "link-loss": "aborted:link-lost",
    "pilot-takeover": "aborted:pilot-takeover",
}
# the safety timeouts that watch each kind, in the order they trip, with the outcome each
# trip leads to (empty: trips at once, whatever its duration). A link loss silences the
# telemetry too: past the telemetry timeout the servo holds; past the link timeout we stop
# sending and the autopilot's own failsafe is in charge.
FAULT_LADDER: dict[str, tuple[tuple[str, str], ...]] = {
    "target-loss": (("target", "hold:target-lost"),),
    "telemetry-loss": (("telemetry", "hold:telemetry-stale"),),
    "nan-telemetry": (("telemetry", "hold:telemetry-stale"),),
    "link-loss": (("telemetry", "hold:telemetry-stale"), ("link", "aborted:link-lost")),
    "pilot-takeover": (),
}
WIRE_KINDS = frozenset({"telemetry-loss", "nan-telemetry", "link-loss"})
RIDE_MARGIN_S = 0.1
RIDDEN_THROUGH = "converged"


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """KIND@T[:DUR]: inject KIND at T s after servo engagement, for DUR s (None: until the end)."""

    kind: str
    at_s: float
    dur_s: float | None = None

    def active(self, rel_s: float) -> bool:
        return rel_s >= self.at_s and (self.dur_s is None or rel_s < self.at_s + self.dur_s)

    @property
    def end_s(self) -> float:
        """When it stops (s after engagement; inf: never)."""
        return math.inf if self.dur_s is None else self.at_s + self.dur_s

    def __str__(self) -> str:
        return f"{self.kind}@{self.at_s:g}" + (f":{self.dur_s:g}" if self.dur_s else "")

    def designed(self, timeouts_s: dict[str, float]) -> frozenset[str]:
        """The outcomes that are its designed safe state, given the safety timeouts (s) by
        name ('target', 'telemetry', 'link'). A fault shorter than its timeout is ridden
        through: 'converged'."""
        ladder = FAULT_LADDER[self.kind]
        if self.dur_s is None or not ladder or any(name not in timeouts_s for name, _ in ladder):
            return frozenset({FAULT_OUTCOMES[self.kind]})
        out, below = set(), RIDDEN_THROUGH
        for name, trip in ladder:
            t = timeouts_s[name]
            if self.dur_s < t - RIDE_MARGIN_S:
                out.add(below)
                return frozenset(out)
            if self.dur_s <= t + RIDE_MARGIN_S:
                out |= {below, trip}   # at the limit either is right
                return frozenset(out)
            below = trip
        return frozenset(out | {below})


def parse_fault(text: str) -> FaultSpec:
    """'target-loss@3', 'link-loss@2.5:4'. Raises ConfigError with the accepted forms."""
    kind, sep, rest = text.strip().partition("@")
    if kind not in FAULT_OUTCOMES or not sep:
        raise ConfigError(f"bad --fault {text!r}: expected KIND@T[:DUR], KIND one of {', '.join(FAULT_OUTCOMES)}")
    at, _, dur = rest.partition(":")
    try:
        at_s = float(at)
        dur_s = float(dur) if dur else None
    except ValueError:
        raise ConfigError(f"bad --fault {text!r}: T and DUR must be seconds") from None
    if not math.isfinite(at_s) or at_s < 0 or (dur_s is not None and (not math.isfinite(dur_s) or dur_s <= 0)):
        raise ConfigError(f"bad --fault {text!r}: T must be >= 0 and DUR > 0 s")
    return FaultSpec(kind, at_s, dur_s)


class FaultInjector:
    """Turns the specs on and off by servo-relative time.

    wire: a WireFaults-like filter (drop_in, drop_out, drop_telemetry, nan_attitude) on the
    lockstep transport, None in real time (then only target-loss and pilot-takeover work).
    pilot_set_mode(name): the simulated pilot's mode switch; pilot_mode: the autopilot's
    manual mode name (PX4 POSCTL, ArduPilot ALT_HOLD)."""

    def __init__(self, specs=(), wire=None, pilot_set_mode: Callable[[str], None] | None = None,
                 pilot_mode: str = "POSCTL"):
        self.specs: list[FaultSpec] = sorted(specs, key=lambda f: f.at_s)
        self.wire = wire
        self.pilot_set_mode = pilot_set_mode
        self.pilot_mode = pilot_mode
        self.fired: list[str] = []
        self.camera_off = False
        self.takeover_host_s: float | None = None   # when the pilot switched (runner clock)
        if wire is None:
            for f in self.specs:
                if f.kind in WIRE_KINDS:
                    raise ConfigError(f"--fault {f.kind} needs --link inprocess (wire-level fault injection)")

    def __bool__(self) -> bool:
        return bool(self.specs)

    def apply(self, rel_s: float, now_s: float) -> None:
        """Set every fault's state for rel_s s after engagement (call only once engaged)."""
        w = self.wire
        for f in self.specs:
            on = f.active(rel_s)
            if on and f.kind not in self.fired:
                self.fired.append(f.kind)
                if f.kind == "pilot-takeover" and self.pilot_set_mode is not None:
                    self.pilot_set_mode(self.pilot_mode)
                    self.takeover_host_s = now_s
            if f.kind == "target-loss":
                self.camera_off = on
            elif w is None:
                continue
            elif f.kind == "telemetry-loss":
                w.drop_telemetry = on
            elif f.kind == "nan-telemetry":
                w.nan_attitude = on
            elif f.kind == "link-loss":
                w.drop_in = w.drop_out = on

    def pending(self, rel_s: float) -> bool:
        """Some fault has not started yet or is still on."""
        return any(rel_s < f.end_s for f in self.specs)

    def settled_since(self, rel_s: float) -> float:
        """When the last fault ended (s after engagement; -inf with none, inf while one is
        pending): the servo's completion is confirmed only after it."""
        return max((f.end_s for f in self.specs), default=-math.inf)

    def first(self) -> FaultSpec | None:
        """The first fault that fired."""
        if not self.fired:
            return None
        return next(f for f in self.specs if f.kind == self.fired[0])

    def labels(self) -> list[str]:
        return [str(f) for f in self.specs]
