"""Frame sources with time: a camera or video through cv2.VideoCapture, a folder of images.

Every source gives `Frame`s (offboard.vision.pipeline) stamped with their capture time on
the driving clock. Live sources (`VideoSource`) read on a thread and stamp each frame with
clock() - latency_s at arrival (latency_s: the camera's exposure-to-delivery time, measured
or from its data sheet); `latest(now_s)` returns the newest. Files and folders are iterated
in order (`frames()`), or played back on a clock at `fps` through `latest`.

A source that cannot be opened raises FrameSourceError (a ConfigError: the commands exit 2).
Unreadable files give Frame(image=None): no detection, never a traceback. A source that stops
delivering keeps returning its last frame, whose age grows until ImageBearings calls the
target lost (max_age_s).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from offboard.errors import ConfigError
from offboard.vision.pipeline import Frame

IMAGE_EXT = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")


class FrameSourceError(ConfigError):
    """A camera, video, URL or folder that cannot be opened; the message names it."""


def read_image(path) -> np.ndarray | None:
    """An image file as BGR or gray uint8, or None when unreadable (corrupt, empty)."""
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
        if data.size == 0:
            return None
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    except (OSError, cv2.error, ValueError):
        return None
    if img is None or img.size == 0:
        return None
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    return img


class FolderSource:
    """Image files of a folder (sorted by name), or one image file."""

    def __init__(self, path, fps: float = 30.0, clock: Callable[[], float] = time.monotonic):
        p = Path(path)
        if p.is_dir():
            self.files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_EXT)
            if not self.files:
                raise FrameSourceError(f"folder {p} holds no images ({', '.join(IMAGE_EXT)})")
        elif p.is_file():
            self.files = [p]
        else:
            raise FrameSourceError(f"{p}: no such image or folder")
        self.fps = fps
        self.clock = clock
        self._t0: float | None = None

    def frames(self) -> Iterator[Frame]:
        for i, f in enumerate(self.files):
            yield Frame(read_image(f), i / self.fps, i, f.name)

    def latest(self, now_s: float) -> Frame | None:
        """Play the folder at fps from the first call; the last frame stays (and ages)."""
        if self._t0 is None:
            self._t0 = now_s
        i = min(len(self.files) - 1, int((now_s - self._t0) * self.fps))
        return Frame(read_image(self.files[i]), self._t0 + i / self.fps, i, self.files[i].name)


def _capture_arg(spec: str):
    s = str(spec).strip()
    return int(s) if s.isdigit() else s


class VideoSource:
    """cv2.VideoCapture of a camera index ('0'), a video file or a URL (rtsp://, http://).

    live=True: a reader thread keeps only the newest frame (for flight); live=False: frames()
    reads every frame in order (for files). Call close() (or use as a context manager)."""

    def __init__(self, spec, latency_s: float = 0.0, clock: Callable[[], float] = time.monotonic, live: bool = True):
        self.spec = str(spec)
        arg = _capture_arg(spec)
        if isinstance(arg, str) and "://" not in arg and not Path(arg).exists():
            raise FrameSourceError(f"video {arg}: no such file (camera index, video file or URL expected)")
        try:
            self.cap = cv2.VideoCapture(arg)
            opened = self.cap.isOpened()
        except cv2.error:
            opened = False
        if not opened:
            raise FrameSourceError(f"cannot open camera/video {self.spec!r} with OpenCV")
        self.latency_s = latency_s
        self.clock = clock
        self.fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0) or 30.0
        self._newest: Frame | None = None
        self._count = 0
        self.stopped = False
        self._lock = threading.Lock()
        self._run = live
        self._thread: threading.Thread | None = None
        if live:
            self._thread = threading.Thread(target=self._reader, name=f"camera {self.spec}", daemon=True)
            self._thread.start()

    def _reader(self) -> None:
        while self._run:
            try:
                ok, img = self.cap.read()
            except cv2.error:
                ok, img = False, None
            t = self.clock() - self.latency_s
            if not ok:
                self.stopped = True  # end of file or camera gone: the last frame ages out
                return
            self._count += 1
            with self._lock:
                self._newest = Frame(img, t, self._count, self.spec)

    def latest(self, now_s: float) -> Frame | None:
        with self._lock:
            return self._newest

    def frames(self) -> Iterator[Frame]:
        """Every frame of a file in order, stamped at the file's frame rate."""
        i = 0
        while True:
            try:
                ok, img = self.cap.read()
            except cv2.error:
                ok, img = False, None
            if not ok:
                return
            yield Frame(img, i / self.fps, i, f"{Path(self.spec).name}#{i}")
            i += 1

    def close(self) -> None:
        self._run = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.cap.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_frames(spec) -> Iterator[Frame]:
    """Frames of an image, a folder of images, or a video file (in order): for `detect`,
    `calibrate`, `teach`. Raises FrameSourceError at once when it cannot be opened."""
    p = Path(str(spec))
    if p.is_dir() or (p.is_file() and p.suffix.lower() in IMAGE_EXT):
        return FolderSource(p).frames()
    src = VideoSource(spec, live=False)

    def gen():
        try:
            yield from src.frames()
        finally:
            src.close()
    return gen()
