"""Annotated frames: the detected markers, their ids, and the target points used."""

from __future__ import annotations

import cv2
import numpy as np

from offboard.vision.camera import CameraModel
from offboard.vision.detect import TargetView


def annotate(image: np.ndarray, view: TargetView, camera: CameraModel) -> np.ndarray:
    """A BGR copy of the frame with markers (green: target, red: other ids) and the target
    points (filled: measured, hollow: predicted from the other markers)."""
    img = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image[:, :, :3].copy()
    used = set(view.used_ids)
    for mid, c in view.markers.items():
        colour = (0, 200, 0) if mid in used else (0, 0, 255)
        cv2.polylines(img, [np.round(c).astype(np.int32)], True, colour, 1, cv2.LINE_AA)
        cv2.circle(img, tuple(int(round(x)) for x in c[0]), 3, colour, -1)
        cv2.putText(img, str(mid), tuple(int(x) for x in c.mean(axis=0)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1)
    if view.bearings_frd is not None:
        px, front = camera.project_body(view.bearings_frd)
        for i, (p, ok) in enumerate(zip(px, front)):
            if ok and np.all(np.isfinite(p)):
                filled = view.measured[i] if view.measured else True
                cv2.circle(img, (int(round(p[0])), int(round(p[1]))), 5, (255, 160, 0), -1 if filled else 1, cv2.LINE_AA)
    label = "target" if view.bearings_frd is not None else f"lost: {view.reason}"
    cv2.putText(img, label, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 255, 255), 1, cv2.LINE_AA)
    return img


def annotate_to(path, image: np.ndarray, view: TargetView, camera: CameraModel) -> None:
    cv2.imwrite(str(path), annotate(image, view, camera))
