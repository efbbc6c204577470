"""The autopilot's estimate against the simulator's truth, from a .tlog: the statistics the
flavours' estimate errors (sitl.estimate_error) are held to.

The math is that of the shared real-SITL logs' estimate_errors.py: every truth sample
(HIL_STATE_QUATERNION on PX4, SIM_STATE on ArduPilot, lat/lon about GPS_GLOBAL_ORIGIN on a flat
earth) is paired with the newest LOCAL_POSITION_NED and attitude (ATTITUDE or ATTITUDE_QUATERNION,
whichever came last) before it. On top: the wander's time scale, the lag (s) where the autocorrelation of the
horizontal velocity error (per NED axis, mean removed, the two axes' mean) first falls below
1/e. `fly_recorded_way` flies the default mission on a flavour and records its .tlog, so a
flavour's figures come from the same code as the recordings'.

    python -m sitl.harness.estimate_stats FLIGHT.tlog ...          # a recording's figures
    python -m sitl.harness.estimate_stats --fly px4 --after-boot 3 --seeds 0,1,2 [--estimate-errors recorded]
"""

from __future__ import annotations

import argparse
import bisect
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

EARTH_R_M = 6378137.0
QUANTITIES = ("pos_h_m", "pos_v_m", "vel_h_m_s", "vel_v_m_s", "yaw_deg")


@dataclass(frozen=True)
class ErrorRow:
    """Estimate minus truth at one truth sample: t (s, tlog clock), NED position (m), NED
    velocity (m/s) and heading (deg) errors."""

    t_s: float
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    yaw_deg: float


def _yaw_of(w: float, x: float, y: float, z: float) -> float:
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def error_rows(path: str | Path) -> list[ErrorRow]:
    """The estimate's error at every truth sample of a .tlog (see the module docstring)."""
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    truth, att, attq, lpn = [], [], [], []
    origin = None
    types = ["HIL_STATE_QUATERNION", "SIM_STATE", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
             "GPS_GLOBAL_ORIGIN"]
    while (msg := m.recv_match(type=types)) is not None:
        t, ts = msg.get_type(), msg._timestamp
        if t == "GPS_GLOBAL_ORIGIN":
            origin = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        elif t == "HIL_STATE_QUATERNION":
            truth.append((ts, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, msg.vx / 100, msg.vy / 100,
                          msg.vz / 100, _yaw_of(*msg.attitude_quaternion)))
        elif t == "SIM_STATE":
            lat = msg.lat_int * 1e-7 if getattr(msg, "lat_int", 0) else msg.lat
            lon = msg.lon_int * 1e-7 if getattr(msg, "lon_int", 0) else msg.lon
            truth.append((ts, lat, lon, msg.alt, msg.vn, msg.ve, msg.vd, msg.yaw))
        elif t == "ATTITUDE":
            att.append((ts, msg.yaw))
        elif t == "ATTITUDE_QUATERNION":
            attq.append((ts, _yaw_of(msg.q1, msg.q2, msg.q3, msg.q4)))
        else:
            lpn.append((ts, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))
    # one heading estimate, in two messages: the link stops ATTITUDE once ATTITUDE_QUATERNION flows
    att = sorted(att + attq)
    if origin is None:
        return []
    la, ll = [a[0] for a in att], [p[0] for p in lpn]
    coslat = math.cos(math.radians(origin[0]))
    rows = []
    for r in truth:
        i, j = bisect.bisect(ll, r[0]), bisect.bisect(la, r[0])
        if i == 0 or j == 0 or i >= len(lpn):
            continue
        n = math.radians(r[1] - origin[0]) * EARTH_R_M
        e = math.radians(r[2] - origin[1]) * EARTH_R_M * coslat
        d = -(r[3] - origin[2])
        p, a = lpn[i - 1], att[j - 1]
        dyaw = math.degrees((a[1] - r[7] + math.pi) % (2.0 * math.pi) - math.pi)
        rows.append(ErrorRow(r[0], (p[1] - n, p[2] - e, p[3] - d), (p[4] - r[4], p[5] - r[5], p[6] - r[6]), dyaw))
    return rows


def quantile(xs: list[float], p: float) -> float:
    """estimate_errors.py's quantile: the sorted sample at floor(p n)."""
    s = sorted(xs)
    return s[min(len(s) - 1, int(p * len(s)))]


def efold_lag_s(xs: list[float], dt_s: float) -> float:
    """First lag (s) where the autocorrelation of xs (mean removed) is below 1/e."""
    n = len(xs)
    mean = sum(xs) / n
    c = [x - mean for x in xs]
    var = sum(v * v for v in c)
    if var <= 0.0:
        return 0.0
    for lag in range(1, n // 2):
        if sum(c[i] * c[i + lag] for i in range(n - lag)) / var < math.exp(-1.0):
            return lag * dt_s
    return n // 2 * dt_s


def statistics(rows: list[ErrorRow]) -> dict:
    """Median and p90 of |error| per quantity (QUANTITIES), and `wander_s`."""
    if len(rows) < 10:
        return {}
    cols = {
        "pos_h_m": [math.hypot(r.pos_ned_m[0], r.pos_ned_m[1]) for r in rows],
        "pos_v_m": [abs(r.pos_ned_m[2]) for r in rows],
        "vel_h_m_s": [math.hypot(r.vel_ned_m_s[0], r.vel_ned_m_s[1]) for r in rows],
        "vel_v_m_s": [abs(r.vel_ned_m_s[2]) for r in rows],
        "yaw_deg": [abs(r.yaw_deg) for r in rows],
    }
    out: dict = {k: {"median": quantile(v, 0.5), "p90": quantile(v, 0.9)} for k, v in cols.items()}
    dt = (rows[-1].t_s - rows[0].t_s) / (len(rows) - 1)
    out["wander_s"] = 0.5 * sum(efold_lag_s([r.vel_ned_m_s[i] for r in rows], dt) for i in (0, 1))
    out["samples"] = len(rows)
    return out


def pooled_statistics(runs: list[list[ErrorRow]]) -> dict:
    """Quantiles over all runs' samples; wander_s the mean of the runs' (each run its own
    autocorrelation: runs are not one series)."""
    allrows = [r for run in runs for r in run]
    s = statistics(allrows)
    if s:
        s["wander_s"] = sum(statistics(run)["wander_s"] for run in runs) / len(runs)
    return s


RECORDED_LAW = {"control": {"engage_blend_s": 0.0},
                "estimator": {"velocity": "autopilot", "disturbance": False}}


def fly_recorded_way(autopilot: str, after_boot_s: float, seed: int, out_dir: str | Path,
                     estimate_errors: str = "recorded", duration_s: float = 45.0) -> Path:
    """Fly the default mission as the recordings were: the vehicle boots, `after_boot_s` sim
    seconds later the mission starts (take off to 2.5 m on PX4, 3 m on ArduPilot, as recorded),
    servos for duration_s and hands back; the product's .tlog of it is returned."""
    from offboard.config import load_config
    from offboard.logs.recorder import FlightRecorder
    from sitl.harness.lockstep import fly_lockstep
    from offboard.runtime.machine import MissionParams
    from sitl.camera import SimCamera
    from sitl.server import SimVehicle

    # the law as the recordings flew it: the autopilot's velocity, no disturbance term and the
    # goal at once (its engagement transient is what kicked PX4's heading; DERIVATION.md
    # section 9 removes it from today's defaults)
    cfg = load_config(None, autopilot=autopilot).replace(**RECORDED_LAW)
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad, seed=seed)
    v = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(1.5, -1.0, 0.0), estimate_errors=estimate_errors)
    v.advance(after_boot_s)
    path = Path(out_dir) / f"{autopilot}-{after_boot_s:g}s-seed{seed}"
    rec = FlightRecorder(path, cfg, {"command": "estimate_stats", "autopilot": autopilot, "seed": seed})
    takeoff = 2.5 if autopilot == "px4" else 3.0
    try:
        fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=takeoff, servo_duration_s=duration_s), autopilot=autopilot,
                     bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), recorder=rec,
                     max_time_s=duration_s + 120.0)
    finally:
        rec.close()
    return path / "mavlink.tlog"


def _print(name: str, s: dict) -> None:
    line = "  ".join(f"{k} {s[k]['median']:.3f}/{s[k]['p90']:.3f}" for k in QUANTITIES)
    print(f"{name:44s} {line}  wander_s {s['wander_s']:.2f}  (n {s['samples']})")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("tlogs", nargs="*")
    p.add_argument("--fly", choices=("px4", "ardupilot"))
    p.add_argument("--after-boot", type=float, default=3.0)
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--estimate-errors", default="recorded")
    a = p.parse_args(argv)
    for t in a.tlogs:
        _print(Path(t).name, statistics(error_rows(t)))
    if a.fly:
        seeds = [int(s) for s in a.seeds.split(",")]
        with tempfile.TemporaryDirectory() as d:
            runs = [error_rows(fly_recorded_way(a.fly, a.after_boot, s, d, a.estimate_errors)) for s in seeds]
        _print(f"{a.fly} after {a.after_boot:g} s, seeds {a.seeds}", pooled_statistics(runs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
