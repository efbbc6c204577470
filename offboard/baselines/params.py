"""Typed parameters of the baselines: what `make_baseline` needs of the configuration.

The configuration layer builds them (`Config.baseline_params()`, offboard/config/schema.py), as
it builds the controller's (offboard/control/params.py): the baselines never see a Config.
"""

from __future__ import annotations

from dataclasses import dataclass

from offboard.types import Vec3


@dataclass(frozen=True, slots=True)
class BaselineParams:
    """model_points_ned_m: the pad model, the target points (m, NED, about the target centre);
    desired_pos_ned_m: the camera position wanted (m, NED, about the target centre);
    depth_min_m / depth_max_m: the range bounds of the target points (m), whose middle is
    IBVS's one depth estimate."""

    model_points_ned_m: tuple[Vec3, ...]
    desired_pos_ned_m: Vec3
    depth_min_m: float
    depth_max_m: float
