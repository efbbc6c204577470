"""Camera frames -> the law's body bearings, with latency compensation.

`ImageBearings(camera, target, frames)` is a bearing source for the runtime (`Driver`):
called with each new Observation it returns the target's unit bearings in the body frame
(FRD) *at the observation's time*, or None ("target not seen").

Latency: a frame carries its capture time on the driving clock (lockstep: sim time; real
time: time.monotonic). The attitude at capture time is interpolated (slerp) from the
telemetry seen so far, the bearings are rotated into NED with it (p_ned = R(q_capture) p_cam)
and back into the body frame of now with the newest attitude (p_now = R(q_now)^T p_ned). So
a rotation during the 50-200 ms a camera pipeline takes does not become a pose error; the
translation during that time is removed too: the velocity from telemetry integrated since
capture shifts each point by its range (from the camera position that the target's known
geometry gives), p_now ~ r_i p_i - displacement.

Clocks: telemetry samples carry the vehicle time t_s and the arrival t_host_s; the attitude
history is kept on the driving clock as t_s + offset, offset = the lowest (t_host_s - t_s)
seen (transport delay removed); without t_host_s it is t_s and frames must be on that clock.

Per tick the work is a rotation; detection runs once per new frame. Never raises per tick.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from offboard.frames import quat_to_rot
from offboard.vision.camera import CameraModel
from offboard.vision.detect import MarkerTarget, TargetLocator, TargetView, tracking_roi
from offboard.vision.teach import solve_centre


@dataclass(frozen=True)
class Frame:
    """One camera frame. image: HxW (gray) or HxWx3 (BGR) uint8, or None (a dropped or
    corrupt frame). t_capture_s: exposure time on the driving clock (s). index: frame count."""

    image: np.ndarray | None
    t_capture_s: float
    index: int = 0
    source: str = ""


class FrameSource(Protocol):
    def latest(self, now_s: float) -> Frame | None:
        """The newest frame delivered by now_s (on the driving clock), or None."""


def slerp(q0, q1, s: float):
    """Spherical interpolation between unit quaternions (w, x, y, z), s in [0, 1]."""
    d = sum(a * b for a, b in zip(q0, q1))
    if d < 0.0:
        q1, d = tuple(-c for c in q1), -d
    if d > 0.9995:
        q = tuple(a + s * (b - a) for a, b in zip(q0, q1))
    else:
        th = math.acos(min(1.0, d))
        sa, sb = math.sin((1.0 - s) * th) / math.sin(th), math.sin(s * th) / math.sin(th)
        q = tuple(sa * a + sb * b for a, b in zip(q0, q1))
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q)


class AttitudeHistory:
    """Attitude (and velocity) samples on the driving clock, for interpolation at capture
    times and the displacement since."""

    def __init__(self, span_s: float = 1.0):
        self.span_s = span_s
        self._buf: deque = deque()
        self.offset_s: float | None = None
        self.shift_s = 0.0     # driving clock minus vehicle clock for the newest sample

    def add(self, obs) -> float | None:
        """Record an observation-like object (t_s, q_wxyz, optional t_host_s); returns its time
        on the driving clock (None when unusable)."""
        q = getattr(obs, "q_wxyz", None)
        t = getattr(obs, "t_s", None)
        if q is None or t is None or not all(math.isfinite(c) for c in q) or not math.isfinite(t):
            return None
        th = getattr(obs, "t_host_s", None)
        if th is not None and math.isfinite(th):
            off = th - t
            self.offset_s = off if self.offset_s is None else min(self.offset_s, off)
        self.shift_s = (self.offset_s or 0.0) if th is not None else 0.0
        tt = t + self.shift_s
        if self._buf and tt <= self._buf[-1][0]:
            if tt < self._buf[-1][0] - self.span_s:  # time went backwards (reboot): start again
                self._buf.clear()
            else:
                return tt
        v = getattr(obs, "vel_ned_m_s", None)
        # held as Python floats: the displacement sums them in plain float arithmetic
        if v is not None and len(v) == 3 and all(math.isfinite(c) for c in v):
            v = (float(v[0]), float(v[1]), float(v[2]))
        else:
            v = None
        self._buf.append((tt, tuple(q), v))
        while len(self._buf) > 2 and self._buf[0][0] < tt - self.span_s:
            self._buf.popleft()
        return tt

    def at(self, t_s: float):
        """q at t_s: slerp between the samples around it, clamped to the oldest/newest."""
        if not self._buf:
            return None
        if t_s <= self._buf[0][0]:
            return self._buf[0][1]
        if t_s >= self._buf[-1][0]:
            return self._buf[-1][1]
        prev = self._buf[0]
        for cur in self._buf:
            if cur[0] >= t_s:
                s = (t_s - prev[0]) / max(1e-12, cur[0] - prev[0])
                return slerp(prev[1], cur[1], s)
            prev = cur
        return self._buf[-1][1]

    def displacement(self, t0_s: float, t1_s: float) -> tuple[float, float, float] | None:
        """NED displacement (m) from t0_s to t1_s: the velocity samples held until the next
        one, integrated (the first held backwards before it); None when a sample in the span
        has no velocity. The walk starts at the newest sample at or before t0_s: the older
        ones end before the span."""
        buf = self._buf
        dn = de = dd = 0.0
        if not buf or t1_s <= t0_s:
            return dn, de, dd
        seg = []
        for item in reversed(buf):
            seg.append(item)
            if item[0] <= t0_s:
                break
        seg.reverse()
        last = len(seg) - 1
        for k, (t, _, v) in enumerate(seg):
            t_next = seg[k + 1][0] if k < last else t1_s
            a, b = max(t, t0_s), min(t_next, t1_s)
            if k == 0 and t0_s < t:
                a = t0_s  # before the oldest sample (seg[0] is buf[0] then): hold it backwards
            if b > a:
                if v is None:
                    return None
                h = b - a
                dn += h * v[0]
                de += h * v[1]
                dd += h * v[2]
        return dn, de, dd


def _rot(q) -> np.ndarray:
    return np.array(quat_to_rot(q), dtype=float).reshape(3, 3)


class ImageBearings:
    """Bearing source on camera frames: `__call__(obs) -> tuple of body bearings | None`.

    camera: the calibrated CameraModel (with the mount). target: MarkerTarget (which marker is
    which target point). frames: a FrameSource (`latest(now_s)`). max_age_s: the newest frame
    that showed the target is used (rotated to now) until it is this old (capture to now): it
    bridges a target out of view for a moment; a camera that stops, or a target gone for
    longer, -> None (target lost: the mission's target timeout then holds). It must exceed the
    camera's latency (default 0.4 s: 0.1 s latency + 0.3 s of coasting).
    compensate: rotate by the attitude change since capture (False: use the frame as is).
    corner_noise_px: extra Gaussian noise on detected corners (tests; 0 in use). seed: its seed.
    translate: also remove the translation since capture (the observations' velocity
    integrated, ranges from the target's known geometry: p_now ~ r_i p_i - displacement).
    After each call, `capture` is (capture time on the vehicle clock, NED bearings at capture)
    of the frame the bearings came from, None when there were none: the velocity filter fuses
    the frame at its own time (Observation.bearings_capture).
    track: search the next frame only around where the whole target was (fewer pixels to
    search); the whole frame is searched whenever that finds less than every target marker.
    """

    def __init__(self, camera: CameraModel, target: MarkerTarget | None = None, frames: FrameSource | None = None,
                 *, detector=None, max_age_s: float = 0.4, compensate: bool = True,
                 corner_noise_px: float = 0.0, seed: int = 0, history_s: float = 1.0, track: bool = True,
                 translate: bool = True):
        self.camera = camera
        self.target = target or MarkerTarget()
        self.frames = frames
        self.locator = TargetLocator(camera, self.target, detector)
        self.max_age_s = max_age_s
        self.compensate = compensate
        self.corner_noise_px = corner_noise_px
        self._rng = np.random.default_rng(seed)
        self.history = AttitudeHistory(history_s)
        self._frame_key = None
        self._ned: np.ndarray | None = None      # bearings of the last frame in NED
        self._cam_body: np.ndarray | None = None  # ... and in the body frame at capture
        self._t_capture: float | None = None   # newest frame's capture time
        self._t_seen: float | None = None      # ... of the newest frame that showed the target
        self.ticks_coasted = 0
        self.frames_partial = 0   # frames that showed the target partly (points predicted)
        self.last_view: TargetView | None = None
        self.frames_used = 0
        self.frames_lost = 0
        self.errors = 0
        self.track = track
        self.translate = translate
        self._ranges: np.ndarray | None = None
        self._points = np.asarray(self.target.points_m, dtype=float).reshape(-1, 3)
        self._roi = None
        self.full_searches = 0
        self.capture: tuple | None = None
        self._capture: tuple | None = None      # the newest frame that showed the target's

    def __call__(self, obs) -> tuple | None:
        self.capture = None
        try:
            b = self._bearings(obs)
        except Exception:  # noqa: BLE001 - a vision fault is "target not seen", never a crash
            self.errors += 1
            return None
        if b is not None:
            self.capture = self._capture
        return b

    def _bearings(self, obs) -> tuple | None:
        now = self.history.add(obs)
        if now is None or self.frames is None:
            return None
        frame = self.frames.latest(now)
        if frame is not None and math.isfinite(frame.t_capture_s):
            key = (frame.index, frame.t_capture_s, id(frame.image))
            if key != self._frame_key:
                self._frame_key = key
                self._new_frame(frame)
        # the newest frame that showed the target, while it is at most max_age_s old: a frame
        # without it (out of view for a moment, blur) or no new frame coasts on the last
        # inertial bearings, rotated into the body frame of now
        if self._ned is None or self._t_seen is None or now - self._t_seen > self.max_age_s:
            return None
        if self._t_seen != self._t_capture:
            self.ticks_coasted += 1
        if not self.compensate:
            b = self._cam_body
        else:
            ned = self._ned
            if self.translate and self._ranges is not None:
                d = self.history.displacement(self._t_seen, now)
                if d is not None and any(d):
                    P = self._ranges[:, None] * ned - np.array(d)
                    ned = P / np.linalg.norm(P, axis=1, keepdims=True)
            b = ned @ _rot(obs.q_wxyz)  # rows: R^T p
        return tuple(map(tuple, b.tolist()))   # 3-tuples of Python floats, as the law takes them

    def _new_frame(self, frame: Frame) -> None:
        self._t_capture = frame.t_capture_s
        view = self.locate(frame.image)
        self.last_view = view
        if view.bearings_frd is None:
            self.frames_lost += 1
            return
        q_c = self.history.at(frame.t_capture_s)
        if q_c is None:
            return
        self.frames_used += 1
        self._t_seen = frame.t_capture_s
        self._cam_body = view.bearings_frd
        self._ned = view.bearings_frd @ _rot(q_c).T
        # the fix takes the measured points only: a point predicted from the others (a target
        # partly out of view) adds no information, and at the image's edge it is the worst one
        meas = view.measured if len(view.measured) == len(self._ned) else (True,) * len(self._ned)
        self.frames_partial += not all(meas)
        self._capture = (frame.t_capture_s - self.history.shift_s,
                         tuple(tuple(r) if m else None for r, m in zip(self._ned.tolist(), meas)))
        self._ranges = None
        if self.translate and len(self.target.points_m) >= 2:
            try:  # ranges at capture from the target's geometry (least-squares camera position)
                c = solve_centre(self._points, self._ned)
                self._ranges = np.linalg.norm(self._points - c, axis=1)
            except (ValueError, np.linalg.LinAlgError):
                self._ranges = None

    @property
    def no_usable_view(self) -> bool:
        """True when the newest frame showed no target marker wholly inside the image (what the
        law gets is then coasted or None): below a nested pad's small marker, the landing
        phase goes on on its estimate."""
        v = self.last_view
        return v is None or v.bearings_frd is None or not v.in_view

    def locate(self, image) -> TargetView:
        """Detection (in the tracking window, else the whole frame) and the partial-visibility
        rule on one image (corner noise added)."""
        view = None
        if self._roi is not None:
            view = self.locator.locate(image, self._roi)
            if view.bearings_frd is None or not all(view.measured):
                view = None
        if view is None:
            self.full_searches += 1
            view = self.locator.locate(image)
        self._roi = tracking_roi(view, image.shape[:2]) if self.track and view.bearings_frd is not None else None
        if self.corner_noise_px <= 0.0 or not view.markers or view.reason.startswith("frame size"):
            return view
        noisy = {m: c + self._rng.normal(0.0, self.corner_noise_px, c.shape) for m, c in view.markers.items()}
        return self.locator.from_markers(noisy)
