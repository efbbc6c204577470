"""A tiny closed loop that writes a real flight log: for tests, benchmarks and the plot example.

Not a simulator of record (that is sitl/, which offboard must not import): a point mass with
a first-order body-rate loop and a linear thrust model, flown by the real Controller from a
virtual camera, with the state machine a runtime would have (takeoff -> servo, a target loss
-> hold with a failsafe -> servo), recorded through FlightRecorder together with the MAVLink
traffic such a flight would have had (as the autopilot would send it, float32).
"""

from __future__ import annotations

import time
from pathlib import Path

from offboard.config import Config, load_config
from offboard.control.controller import Controller
from offboard.frames import euler_to_quat, quat_mul, quat_normalize, quat_to_rot
from offboard.logs.recorder import FlightRecorder
from offboard.safety.envelope import clamp_to_envelope, level_hold_command
from offboard.types import Observation
from offboard.vision.virtual import target_points_ned, virtual_bearings

G = 9.80665


def synthetic_flight(path_dir: str | Path, cfg: Config | None = None, duration_s: float = 10.0,
                     target_ned_m=(0.0, 0.0, 0.0), start_ned_m=(0.8, -0.6, -3.0),
                     loss=(6.0, 6.7), record_resets: bool = True, tlog: bool = True,
                     vehicle_hover_norm: float = 0.5, t0_s: float = 5.0) -> dict:
    """Fly and record. Time on a 10 ms grid from t0_s (so MAVLink's ms timestamps are exact).
    loss: (start, end) s after t0 in which the camera sees nothing (None to skip).
    record_resets: call recorder.controller_reset (else replay must infer the resets).
    Returns a summary: ticks, steps, commands (list of the Commands sent), target_ned_m."""
    cfg = cfg or load_config(None)
    rec = FlightRecorder(path_dir, cfg, {"source": "synthetic", "target_ned_m": list(target_ned_m),
                                        "hover_thrust_norm": cfg.vehicle.hover_thrust_norm})
    mav = None
    if tlog:
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    points = target_points_ned(target_ned_m, cfg.target.points_m)
    m = cfg.vehicle.mass_kg
    tau = 0.05
    pos = list(start_ned_m)
    vel = [0.3, -0.2, 0.1]
    q = euler_to_quat(0.05, -0.04, 0.3)
    w = [0.0, 0.0, 0.0]
    wcmd, thr = (0.0, 0.0, 0.0), vehicle_hover_norm
    ctrl = Controller(cfg, cfg.vehicle.hover_thrust_norm)
    state = "takeoff"
    sent = []
    steps = 0
    dt = 0.01
    n = int(round(duration_s / dt))
    wall0 = time.time()
    for k in range(n + 1):
        ms = int(round(t0_s * 1000)) + 10 * k
        t = ms / 1000.0
        R = quat_to_rot(q)
        # specific force in FRD: thrust along -z (drag adds a little along -v)
        T = m * G * thr / vehicle_hover_norm
        acc_ned = [-R[2] * T / m - 0.1 * vel[0], -R[5] * T / m - 0.1 * vel[1], G - R[8] * T / m - 0.1 * vel[2]]
        f = (acc_ned[0], acc_ned[1], acc_ned[2] - G)
        acc_frd = (R[0] * f[0] + R[3] * f[1] + R[6] * f[2], R[1] * f[0] + R[4] * f[1] + R[7] * f[2],
                   R[2] * f[0] + R[5] * f[1] + R[8] * f[2])
        seen = not (loss is not None and loss[0] <= t - t0_s < loss[1])
        b = virtual_bearings(points, tuple(pos), q, cfg.camera.fov_deg, cfg.camera.mount_rpy_deg) if seen else None
        obs = Observation(t, q, tuple(w), tuple(vel), b, tuple(pos), acc_frd)
        wall = wall0 + (t - t0_s)
        if mav is not None:
            if k % 100 == 0:
                rec.mavlink_in(wall, mav.heartbeat_encode(2, 12, 129 if state != "takeoff" else 1,
                                                          6 << 16 if state == "servo" else 4 << 16, 4).pack(mav))
            rec.mavlink_in(wall, mav.attitude_quaternion_encode(ms, *q, *w, [0.0, 0.0, 0.0, 0.0]).pack(mav))
            rec.mavlink_in(wall, mav.local_position_ned_encode(ms, *pos, *vel).pack(mav))
            rec.mavlink_in(wall, mav.highres_imu_encode(ms * 1000, *acc_frd, *w, 0, 0, 0, 1013.0, 0, 0, 20.0, 0x3f).pack(mav))
        rec.observation(obs)
        # the state machine of a runtime, much reduced
        if (state == "takeoff" and t - t0_s >= 0.5) or (state == "hold" and b is not None):
            rec.event("tr", t, None, state, "servo", "target acquired" if state == "takeoff" else "target reacquired")
            state = "servo"
            ctrl.reset(obs)
            if record_resets:
                rec.controller_reset(obs.t_s, cfg.vehicle.hover_thrust_norm, None)
        elif state == "servo" and b is None:
            rec.event("tr", t, None, "servo", "hold", "target lost")
            rec.event("fs", t, None, "target_lost", "hold", "target not seen: level hold")
            state = "hold"
        if state == "servo":
            cmd, st = ctrl.step(obs)
            cmd = clamp_to_envelope(cmd, obs, cfg.limits, ctrl.estimator.hover_norm)[0]  # the wire gate
            rec.status(st)
            steps += 1
        else:
            cmd = level_hold_command(obs, cfg.vehicle.hover_thrust_norm, cfg.limits)
        rec.command(cmd)
        sent.append(cmd)
        if mav is not None:
            rec.mavlink_out(wall + 0.001, gcs.set_attitude_target_encode(ms, 1, 1, 128, [1.0, 0.0, 0.0, 0.0],
                                                                          *cmd.rate_frd_rad_s, cmd.thrust_norm).pack(gcs))
        wcmd, thr = cmd.rate_frd_rad_s, cmd.thrust_norm
        # integrate one step (explicit Euler is plenty for a test vehicle)
        for i in range(3):
            w[i] += (wcmd[i] - w[i]) * dt / tau
            pos[i] += vel[i] * dt
            vel[i] += acc_ned[i] * dt
        q = quat_normalize(quat_mul(q, (1.0, 0.5 * w[0] * dt, 0.5 * w[1] * dt, 0.5 * w[2] * dt)))
    rec.close({"ticks": n + 1, "steps": steps, "final_pos_ned_m": pos})
    return {"ticks": n + 1, "steps": steps, "commands": sent, "target_ned_m": tuple(target_ned_m),
            "final_pos_ned_m": tuple(pos)}
