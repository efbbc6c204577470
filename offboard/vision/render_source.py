"""A frame source of rendered images: a camera with a frame rate and a latency, rendering
from the vehicle's TRUE pose (the in-process SITL's truth, or an external SITL's ground truth
that the link receives: `offboard fly --camera images`).

`RenderedFrames(renderer, truth, rate_hz=30, latency_s=0.1)`: on `latest(now_s)` (now on the
driving clock, lockstep: sim time) a frame is exposed whenever a frame period has passed,
rendered from `truth()` at that moment and stamped with that capture time; it is delivered
`latency_s` later. `stop_at_s` makes the camera stop delivering (a camera fault), until
`resume_at_s` when given (a camera that comes back). `stamp(truth, now_s)`, when set, gives
the capture time of a frame rendered from that truth sample on the driving clock: an external
SITL's truth is a sample of its own time, a few ms before the observation that asked for the
frame, and the pipeline rotates the frame with the attitude of its stamp.
"""

from __future__ import annotations

from collections import deque
from typing import Callable

from offboard.vision.pipeline import Frame
from offboard.vision.render import Renderer


class RenderedFrames:
    """truth() -> an object with pos_ned_m, q_wxyz and (optionally) rate_frd_rad_s, or None
    (no frame then): `lambda: vehicle.truth` in process, `lambda: link.truth` (TruthSample)
    against an external SITL."""

    def __init__(self, renderer: Renderer, truth: Callable[[], object], rate_hz: float = 30.0,
                 latency_s: float = 0.1, stop_at_s: float | None = None, resume_at_s: float | None = None):
        if not rate_hz > 0 or latency_s < 0:
            raise ValueError("rate_hz must be > 0 and latency_s >= 0")
        self.renderer = renderer
        self.truth = truth
        self.period_s = 1.0 / rate_hz
        self.latency_s = latency_s
        self.stop_at_s = stop_at_s
        self.resume_at_s = resume_at_s
        self._next_capture_s: float | None = None
        self._queue: deque = deque()
        self._newest: Frame | None = None
        self.rendered = 0
        self.stamp: Callable[[object, float], float] | None = None

    def stopped(self, now_s: float) -> bool:
        """Is the camera not delivering at now_s (between stop_at_s and resume_at_s)?"""
        if self.stop_at_s is None or now_s < self.stop_at_s:
            return False
        return self.resume_at_s is None or now_s < self.resume_at_s

    def latest(self, now_s: float) -> Frame | None:
        if self._next_capture_s is None:
            self._next_capture_s = now_s
        if now_s >= self._next_capture_s and not self.stopped(now_s):
            tr = self.truth()
            if tr is not None:  # no ground truth yet (an external SITL before its first sample)
                img = self.renderer.render(tr.pos_ned_m, tr.q_wxyz, getattr(tr, "rate_frd_rad_s", None) or (0.0, 0.0, 0.0))
                self.rendered += 1
                t_cap = now_s if self.stamp is None else min(now_s, self.stamp(tr, now_s))
                self._queue.append(Frame(img, t_cap, self.rendered, "render"))
            # the next exposure one period after this one's slot: no drift, no burst
            self._next_capture_s += self.period_s * max(1, int((now_s - self._next_capture_s) / self.period_s) + 1)
        while self._queue and self._queue[0].t_capture_s + self.latency_s <= now_s + 1e-9:
            self._newest = self._queue.popleft()
        return self._newest
