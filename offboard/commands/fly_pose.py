"""Where `offboard fly --camera virtual` puts its camera: the pose the virtual bearings are
computed from and the flight is judged by (`--pose-source`).

  truth     the simulator's ground truth the link received (contract 4: link.truth, a
            TruthSample in local NED; PX4 SITL HIL_STATE_QUATERNION, ArduPilot SIM_STATE)
  estimate  the autopilot's own position estimate (LOCAL_POSITION_NED) and attitude
  anchored  the autopilot's velocity integrated, pulled to its estimate with --anchor-tau
            (offboard/runtime/anchored.py): smoother than the estimate, but it drifts with it
  None      (the default) truth whenever the autopilot sends it, anchored otherwise

This is the command's side of the choice; the runtime reports `position_source` and judges
by truth where it has it.
"""

from __future__ import annotations

from offboard.runtime.anchored import AnchoredPosition
from offboard.types import Observation

SOURCES = ("truth", "estimate", "anchored")
LABELS = {"truth": "sim-truth", "estimate": "estimate", "anchored": "anchored"}


class CameraPose:
    """pose(obs) -> (pos_ned_m, q_wxyz) or None, from the chosen source; `used` counts which
    source gave each pose so the summary can say what the flight was judged by."""

    def __init__(self, link, source: str | None, anchor_tau_s: float):
        self.link = link
        self.source = source
        self.anchored = AnchoredPosition(anchor_tau_s)
        self.used: dict[str, int] = {s: 0 for s in SOURCES}
        self.last: tuple | None = None

    def _truth(self):
        tr = getattr(self.link, "truth", None)
        return None if tr is None else (tuple(tr.pos_ned_m), tuple(tr.q_wxyz))

    def pose(self, obs: Observation):
        anchored = self.anchored.update(obs)  # always updated: it must be warm if truth stops
        if self.source in ("truth", None):
            tr = self._truth()
            if tr is not None or self.source == "truth":
                return self._use("truth", tr)
        if self.source == "estimate":
            return self._use("estimate", None if obs.pos_ned_m is None else (obs.pos_ned_m, obs.q_wxyz))
        return self._use("anchored", None if anchored is None else (anchored, obs.q_wxyz))

    def _use(self, source: str, pose):
        if pose is not None:
            self.used[source] += 1
        self.last = pose
        return pose

    def label(self) -> str:
        """'sim-truth' | 'estimate' | 'anchored' (the source that gave most poses), or the
        chosen one when none came."""
        best = max(SOURCES, key=lambda s: self.used[s])
        if self.used[best] == 0:
            return LABELS[self.source or "anchored"]
        return LABELS[best]
