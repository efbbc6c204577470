"""One campaign flight: a scenario flown by one controller through the product's runtime.

Every flight is `sitl.harness.lockstep.fly_lockstep`: the Mission state machine and the
FlightRunner over the product's pymavlink link on the in-memory transport, with the product's
takeoff, prestream, engage, watchdog and failsafes and hand-back. Only the law differs: the
backstepping controller (law=None) or a baseline from `offboard.baselines.factory.make_baseline`.

The scenario enters only as what a user or the world would change:
- the vehicle: start position and yaw, wind and gusts (SimVehicle);
- the sensing chain: telemetry latency and drop-outs (campaign_wire.DelayedVehicle), the camera
  (campaign_scenario.PerturbedCamera: mount and focal-length error, bearing noise) seeing the
  pose of the same delayed instant;
- the user's config: the marker model (points scaled by marker_scale), the depth bounds (times
  depth_factor), the control rate (control.rate_hz), the goal (metric: desired.position_m; taught:
  the product's teach-by-showing of the bearings seen at the true goal).
Judged by SITL truth against the true goal (pad centre + the configured desired position),
never by the estimate: success = the servo ran its whole time without a failsafe (outcome
'done'), no crash, and the true error at the end of the servo below SUCCESS_TOL_M.
Frames: NED (pad centre at the origin), FRD; m, s, rad unless named deg.
"""

from __future__ import annotations

import math

from offboard.config import Config, load_config
from offboard.frames import euler_to_quat
from offboard.runtime.report import tilt_deg
from offboard.types import Observation
from sitl.harness.campaign_scenario import PerturbedCamera, Scenario
from sitl.harness.campaign_wire import DelayedVehicle
from sitl.options import SimOptions
from sitl.server import SimVehicle

SERVO_S = 20.0           # servo time per flight (s): the default scenario settles in < 8 s; slower laws get time
SUCCESS_TOL_M = 0.10     # success: true final error below this, no crash, the servo not cut short
LEVEL_Q = (1.0, 0.0, 0.0, 0.0)


def law_config(scn: Scenario, base: Config) -> tuple[Config, tuple | None]:
    """The config a user of this scenario flies (every controller the same): the marker model
    scaled by marker_scale, the depth bounds times depth_factor, the scenario's control rate
    with the law's gains scheduled for it (rate_scheduled),
    and for a taught goal the desired position the product's teach-by-showing solves from the
    bearings seen at the true goal (with that model). Returns (cfg, taught) with taught =
    (bearings_frd, q_wxyz) recorded at the goal (None: metric goal)."""
    from offboard.vision.teach import teach

    g = base.gains
    model = [[v * scn.marker_scale for v in p] for p in base.target.points_m]
    cfg = base.replace(target={"points_m": model}, control={"rate_hz": scn.control_rate_hz},
                       gains={"depth_min_m": g.depth_min_m * scn.depth_factor,
                              "depth_max_m": g.depth_max_m * scn.depth_factor})
    cfg = rate_scheduled(cfg)
    if scn.goal != "taught":
        return cfg, None
    goal = tuple(base.desired.position_m)
    teacher = PerturbedCamera(base.target.points_m, base.camera.fov_deg, scn, noise=False)
    b = teacher.observe(goal, LEVEL_Q)
    if b is None:
        return cfg, None
    taught = teach([Observation(0.0, LEVEL_Q, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), b)], cfg.target.points_m)
    return cfg.replace(desired={"position_m": [float(c) for c in taught.position_m]}), (b, LEVEL_Q)


def rate_scheduled(cfg: Config) -> Config:
    """The gains the product's checker passes at cfg's control rate (gains.schedule_for_rate):
    a user at a low rate cannot fly gains `offboard fly` refuses. cfg unchanged when they pass
    already or when no scheduled k1 does (the flight then shows what the failing gains do)."""
    from offboard.control.gains import schedule_for_rate

    g = schedule_for_rate(cfg.gain_check_params())
    if g is None or g.law.k1 == cfg.gains.k1:
        return cfg
    return cfg.replace(gains={"k1": g.law.k1}, estimator={"disturbance_rate": g.disturbance.rate})


def make_law(controller: str, cfg: Config, taught):
    """None for the backstepping controller (the Mission's own), else the baseline."""
    if controller == "backstepping":
        return None
    from offboard.baselines.factory import make_baseline
    from offboard.vision.pnp import pad_pose

    return make_baseline(controller, cfg.baseline_params(), solver=pad_pose, taught=taught)


def fly(scn: Scenario, controller: str, cfg: Config | None = None, servo_s: float = SERVO_S,
        estimate_errors: str = SimOptions.estimate_errors) -> dict:
    """Fly one scenario with one controller; the result row (plain JSON types). estimate_errors:
    how the SITL's estimate errs (sitl.estimate_error), the same for every law."""
    from sitl.harness.lockstep import fly_lockstep
    from offboard.runtime.machine import MissionParams

    base = cfg or load_config(None, autopilot=scn.autopilot)
    lcfg, taught = law_config(scn, base)
    law = make_law(controller, lcfg, taught)
    sim = SimVehicle(scn.autopilot, seed=scn.seed, start_pos_ned_m=(scn.start_n_m, scn.start_e_m, 0.0),
                     boot_position_delay_s=0.0, estimate_errors=estimate_errors,
                     wind_ned_m_s=scn.wind_ned_m_s, gust_std_m_s=scn.gust_std_m_s)
    sim.vehicle.body.set_state(q_wxyz=euler_to_quat(0.0, 0.0, math.radians(scn.yaw_deg)))
    veh = DelayedVehicle(sim, scn.latency_s, scn.dropout_per_s, scn.dropout_len_s, seed=scn.seed + 2)
    camera = PerturbedCamera(base.target.points_m, base.camera.fov_deg, scn)
    goal = tuple(base.desired.position_m)      # the true goal: pad centre (origin) + desired
    track = {"engaged_events": None, "last_bad": 0.0, "peak": 0.0, "err": math.inf, "t0": None}

    def progress(_t, mission, _metrics):
        if mission.state != "servo":
            return
        now = sim.t_s
        if track["t0"] is None:
            track["t0"], track["engaged_events"] = now, len(sim.events)
            veh.dropouts_on = True
        tr = sim.truth
        err = math.dist(tr.pos_ned_m, goal)
        track["err"] = err
        track["peak"] = max(track["peak"], tilt_deg(tr.q_wxyz))
        if err >= SUCCESS_TOL_M:
            track["last_bad"] = now - track["t0"]

    params = MissionParams(takeoff_alt_m=scn.start_height_m, servo_duration_s=servo_s, handback_watch_s=0.0)
    r = fly_lockstep(veh, lcfg, params, autopilot=scn.autopilot, bearings=lambda _tr: camera.observe(*veh.seen_pose()),
                     goal_ned_m=goal, confirm_s=math.inf, linger_s=0.0, max_time_s=servo_s + 90.0,
                     progress=progress, law=law)
    return row(scn, controller, r.summary, sim, veh, track)


def row(scn: Scenario, controller: str, s: dict, sim, veh: DelayedVehicle, track: dict) -> dict:
    """The campaign's row from the runner's summary and the truth tracked during the servo."""
    fs = s.get("failsafes") or []
    engaged = track["t0"] is not None
    crashed = s.get("outcome") == "crashed"
    evs = [e for _, e in sim.events[track["engaged_events"]:]] if engaged else []
    mission_outcome = _mission_outcome(s)
    done = mission_outcome == "done"
    err = track["err"] if engaged else None
    ok = bool(engaged and not crashed and done and err is not None and err < SUCCESS_TOL_M)
    if not engaged:
        outcome = "not-engaged"
    elif crashed:
        outcome = "crashed"
    elif ok:
        outcome = "converged"
    elif not done:
        outcome = mission_outcome or "left-offboard"
    else:
        outcome = "not-converged"
    return {
        "index": scn.index, "controller": controller, "flown_by": s.get("controller"), "goal": scn.goal,
        "autopilot": scn.autopilot,
        "success": ok, "crashed": crashed, "engaged": engaged,
        "final_error_m": round(err, 4) if err is not None and math.isfinite(err) else None,
        "settle_s": round(track["last_bad"], 3) if ok else None,
        "peak_tilt_deg": round(track["peak"], 2) if engaged else None,
        "autopilot_failsafes": sum(1 for e in evs if "failsafe" in e or "timeout" in e),
        "holds_target": sum(1 for f in fs if f["kind"] == "target-lost"),
        "holds_stale": sum(1 for f in fs if f["kind"] == "telemetry-stale"),
        "dropouts": veh.dropouts, "servo_s": s.get("servo_time_s"), "mission": mission_outcome,
        "outcome": outcome, "mode_at_end": s.get("vehicle_mode_at_end"),
    }


def _mission_outcome(s: dict) -> str | None:
    """The Mission's own outcome ('done', 'hold:telemetry-stale', ...) from the summary: the
    runner's verdict turns 'done' into converged / timeout on its 5 cm rule."""
    out = s.get("outcome")
    if out in ("converged", "timeout"):
        return "done"
    return out
