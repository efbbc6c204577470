"""`make_baseline(kind, params, ...)`: a BaselineController from the baselines' typed
parameters (`BaselineParams`, built by `Config.baseline_params()`), so the runtime, the CLI and
the campaign set up a baseline the same way.

Goal: metric (the pad model and params.desired_pos_ned_m, the camera position wanted relative
to the pad centre, NED, m) or taught (`taught` = (bearings_frd, q_wxyz) recorded at the goal).
IBVS's one depth estimate is the middle of the depth bounds times depth_factor (the "depth
bounds off by a factor" perturbation); its desired heading is the pad's (yaw 0). PBVS needs the
PnP solver injected (offboard.vision.pnp.pad_pose in the shell): this module stays pure.
"""

from __future__ import annotations

from collections.abc import Sequence

from offboard.baselines.adapter import KINDS, BaselineController, desired_points_for, pbvs_goal_for
from offboard.baselines.ibvs import IbvsParams
from offboard.baselines.params import BaselineParams
from offboard.baselines.pbvs import PoseSolver
from offboard.types import Quat, Vec3

CONTROLLERS = ("backstepping",) + KINDS   # what a user may pick (backstepping: the product's law)


def ibvs_depth_m(params: BaselineParams, depth_factor: float = 1.0) -> float:
    """IBVS's depth estimate (m): the middle of the depth bounds, times depth_factor."""
    return 0.5 * (params.depth_min_m + params.depth_max_m) * depth_factor


def make_baseline(kind: str, params: BaselineParams, *, solver: PoseSolver | None = None,
                  model_points_m: Sequence[Vec3] | None = None, depth_factor: float = 1.0,
                  taught: tuple[Sequence[Vec3], Quat] | None = None) -> BaselineController:
    """The baseline `kind` ('ibvs' | 'pbvs') for params. model_points_m: the pad model (default
    params.model_points_ned_m; a perturbed marker size scales it). ValueError for an unknown
    kind or PBVS without a solver."""
    if kind not in KINDS:
        raise ValueError(f"unknown baseline {kind!r}; choose one of {', '.join(KINDS)}")
    model = [tuple(float(c) for c in p) for p in (model_points_m if model_points_m is not None
                                                   else params.model_points_ned_m)]
    goal = tuple(float(c) for c in params.desired_pos_ned_m)
    if kind == "ibvs":
        return BaselineController("ibvs", desired_points=desired_points_for(model, goal, taught),
                                  ibvs=IbvsParams(depth_est_m=ibvs_depth_m(params, depth_factor)))
    if solver is None:
        raise ValueError("pbvs needs a PnP solver (offboard.vision.pnp.pad_pose)")
    goal_m = pbvs_goal_for(model, goal, solver, taught[0] if taught is not None else None)
    return BaselineController("pbvs", goal_m=goal_m, model_points_m=model, solver=solver)
