"""Where the virtual camera of `offboard fly --camera virtual` is: posed by the simulator's
truth, by the autopilot's estimate, or by the anchored estimate (anchored.py).

    --pose-source truth      the link's TruthSample (PX4 SITL HIL_STATE_QUATERNION, ArduPilot
                             SITL SIM_STATE): what a real camera on that vehicle would see
    --pose-source estimate   the autopilot's LOCAL_POSITION_NED and attitude (it wanders)
    --pose-source anchored   velocity integrated, pulled to the estimate over tau_s
    (default, None)          truth whenever the autopilot sends it (fresh), else anchored

`judge()` is the runner's truth source: the true pose whenever there is truth, else the pose
the camera used, with `label()` naming it ('sim-truth' | 'anchored' | 'estimate').
"""

from __future__ import annotations

from typing import Sequence

from offboard.runtime.anchored import AnchoredPosition
from offboard.types import Observation, Quat, Vec3
from offboard.vision.virtual import virtual_bearings

POSE_SOURCES = ("truth", "estimate", "anchored")
LABELS = {"truth": "sim-truth", "estimate": "estimate", "anchored": "anchored"}


class CameraPose:
    """bearings(obs) for the runner, posed per `source`; truth_max_age_s: truth older than
    this (host clock, against the observation's arrival) counts as absent."""

    def __init__(self, link, points_ned_m: Sequence[Vec3], fov_deg: float, mount_rpy_deg: Sequence[float],
                 source: str | None = None, anchor_tau_s: float = 30.0, truth_max_age_s: float = 0.5):
        if source is not None and source not in POSE_SOURCES:
            raise ValueError(f"pose source {source!r}: one of {', '.join(POSE_SOURCES)}")
        self.link = link
        self.points = [tuple(p) for p in points_ned_m]
        self.fov_deg = fov_deg
        self.mount = tuple(mount_rpy_deg)
        self.source = source
        self.anchor = AnchoredPosition(anchor_tau_s)
        self.truth_max_age_s = truth_max_age_s
        self.used: str | None = None           # what posed the camera on the last sample
        self.pose: tuple[Vec3, Quat] | None = None

    def _truth(self, now_s: float | None):
        tr = getattr(self.link, "truth", None)
        if tr is None:
            return None
        if now_s is not None and tr.t_host_s is not None and now_s - tr.t_host_s > self.truth_max_age_s:
            return None
        return tr

    def pose_for(self, obs: Observation) -> tuple[Vec3, Quat] | None:
        anchored = self.anchor.update(obs)  # always fed: a fallback must not start cold
        tr = self._truth(obs.t_host_s)
        src = self.source or ("truth" if tr is not None else "anchored")
        if src == "truth":
            self.used = "truth"
            return None if tr is None else (tr.pos_ned_m, tr.q_wxyz)
        self.used = src
        pos = obs.pos_ned_m if src == "estimate" else anchored
        return None if pos is None else (pos, obs.q_wxyz)

    def bearings(self, obs: Observation):
        self.pose = self.pose_for(obs)
        if self.pose is None:
            return None
        return virtual_bearings(self.points, self.pose[0], self.pose[1], self.fov_deg, self.mount)

    __call__ = bearings

    def judge(self):
        """The runner's truth source: the true pose when there is truth, else the camera's."""
        tr = getattr(self.link, "truth", None)
        if tr is not None:
            return tr.pos_ned_m, tr.q_wxyz
        return self.pose

    def label(self) -> str:
        if getattr(self.link, "truth", None) is not None:
            return "sim-truth"
        return LABELS.get(self.used or self.source or "anchored", "anchored")
