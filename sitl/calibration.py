"""Figures of merit of the sysid recordings (sitl/data/sysid/*.json.gz), computed the same way
for a recording and for a simulated replay of its setpoint `events`.

A "record" is a dict like the recordings: `events` (setpoints sent: name, rates rad/s FRD,
thrust 0..1, secs, t_s) and `messages` (MAVLink messages as dicts with `mavpackettype`, their
fields and a receive time `t_s`). Times: seconds on the recorder's clock.

Definitions (identical for recorded and simulated data):
- message times: time_boot_ms mapped onto the receive clock by a least-squares clock rate and
  the smallest observed offset (removes receive bursts and clock drift, keeps the latency);
- rate signal: ATTITUDE roll/pitch/yawspeed, centred moving average over +-6 ms;
- t50 / t90: first time after the step's send time at which the normalised response reaches
  0.5 / 0.9; overshoot: peak of the normalised response within the step (yaw: plus 0.25 s
  after it, where ArduPilot's attitude catch-up peaks) minus 1;
- thrust gain: (mean HIGHRES_IMU -zacc in [0.1 s, end] of the +0.08 step minus the same for
  the -0.08 step) / 0.16, m/s^2 per unit throttle;
- noise: standard deviation over the 0.1..0.95 s hover window (before the first step) of the
  ATTITUDE rates and the HIGHRES_IMU specific force.
"""

from __future__ import annotations

import gzip
import json
import math
import os
from typing import Any

DATA_DIR = os.path.join(os.path.dirname(__file__), "data", "sysid")
RECORDINGS = {"px4": "px4-1.18-sih.json.gz", "ardupilot": "arducopter-4.7dev.json.gz"}
STEPS = (("roll+0.6", 0, "rollspeed"), ("pitch+0.6", 1, "pitchspeed"), ("yaw+0.8", 2, "yawspeed"))


def client_takeoff(autopilot: str, sim, gcs, cmd) -> None:
    """Take off to 2.5 m as the recordings' client did: PX4 AUTO.LOITER, arm, NAV_TAKEOFF with
    NaNs (MIS_TAKEOFF_ALT); ArduPilot GUID_OPTIONS 8 (thrust is throttle), GUIDED, arm,
    NAV_TAKEOFF p7 = 2.5 m. cmd(command, *params) sends a COMMAND_LONG; gcs packs messages."""
    from pymavlink.dialects.v20 import ardupilotmega as mav

    if autopilot == "px4":
        cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4, 3)
        cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        cmd(mav.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
    else:
        sim.receive(mav.MAVLink_param_set_message(1, 1, b"GUID_OPTIONS", 8.0, 6).pack(gcs))
        cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4)
        cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.5)


def load_recording(autopilot: str) -> dict[str, Any]:
    """The recorded responses of one autopilot flavour ('px4' or 'ardupilot')."""
    with gzip.open(os.path.join(DATA_DIR, RECORDINGS[autopilot]), "rt") as f:
        return json.load(f)


def _series(rec: dict, mtype: str) -> list[tuple[float, dict]]:
    msgs = [m for m in rec["messages"] if m["mavpackettype"] == mtype]
    if not msgs:
        return []
    if "time_boot_ms" in msgs[0]:
        tb = [m["time_boot_ms"] * 1e-3 for m in msgs]
    else:
        tb = [m["time_usec"] * 1e-6 for m in msgs]
    # the autopilot's clock may run at a slightly different speed (PX4 SIH ran 2% slow):
    # fit the rate by least squares, then take the lower envelope as the zero-jitter offset
    rx = [m["t_s"] for m in msgs]
    n = len(tb)
    mt, mr = sum(tb) / n, sum(rx) / n
    var = sum((a - mt) ** 2 for a in tb)
    k = sum((a - mt) * (b - mr) for a, b in zip(tb, rx)) / var if var > 0 else 1.0
    off = min(r - k * t for r, t in zip(rx, tb))
    return sorted(((k * t + off, m) for m, t in zip(msgs, tb)), key=lambda p: p[0])


def _smooth(ts: list[float], ys: list[float], half_s: float = 0.006) -> list[float]:
    out = []
    j0 = 0
    n = len(ts)
    j1 = 0
    acc = 0.0
    for i in range(n):
        while j1 < n and ts[j1] <= ts[i] + half_s:
            acc += ys[j1]
            j1 += 1
        while ts[j0] < ts[i] - half_s:
            acc -= ys[j0]
            j0 += 1
        out.append(acc / (j1 - j0))
    return out


def _crossing(ts: list[float], ys: list[float], level: float) -> float:
    for i in range(1, len(ts)):
        if ys[i] >= level:
            y0, y1 = ys[i - 1], ys[i]
            if y1 == y0:
                return ts[i]
            return ts[i - 1] + (level - y0) / (y1 - y0) * (ts[i] - ts[i - 1])
    return math.nan


def _std(v: list[float]) -> float:
    m = _mean(v)
    return math.sqrt(sum((a - m) ** 2 for a in v) / len(v)) if len(v) > 1 else math.nan


def _mean(v: list[float]) -> float:
    return sum(v) / len(v) if v else math.nan


def rate_step(rec: dict, name: str) -> dict[str, float]:
    """t50_s, t90_s, overshoot (fraction) and peak (fraction) of one rate step."""
    ev = next(e for e in rec["events"] if e["name"] == name)
    axis = next(a for n, a, _ in STEPS if n == name)
    key = next(k for n, _, k in STEPS if n == name)
    amp = ev["rates"][axis]
    t0 = ev["t_s"]
    att = _series(rec, "ATTITUDE")
    ts = [t for t, _ in att]
    ys = _smooth(ts, [m[key] for _, m in att])
    base = _mean([y for t, y in zip(ts, ys) if t0 - 0.3 <= t < t0])
    tail = 0.25 if axis == 2 else 0.0
    w = [(t - t0, (y - base) / amp) for t, y in zip(ts, ys) if t0 <= t <= t0 + ev["secs"] + tail]
    wt = [t for t, _ in w]
    wy = [y for _, y in w]
    inside = [y for t, y in w if t <= ev["secs"]]
    peak = max(wy) if wy else math.nan
    return {"t50_s": _crossing(wt, wy, 0.5), "t90_s": _crossing(wt, wy, 0.9),
            "overshoot": peak - 1.0, "reached": max(inside) if inside else math.nan}


def thrust_gain(rec: dict) -> float:
    """Local thrust gain near hover (m/s^2 per unit throttle) from the +-0.08 thrust steps."""
    imu = _series(rec, "HIGHRES_IMU")
    evp = next(e for e in rec["events"] if e["name"] == "thrust+0.08")
    evm = next(e for e in rec["events"] if e["name"] == "thrust-0.08")
    hover = rec["events"][0]["thrust"]

    def win(ev: dict) -> float:
        return _mean([-m["zacc"] for t, m in imu if ev["t_s"] + 0.1 <= t <= ev["t_s"] + ev["secs"]])

    return (win(evp) - win(evm)) / (evp["thrust"] - evm["thrust"]) if hover else math.nan


def noise(rec: dict, t0: float = 0.1, t1: float = 0.95) -> dict[str, float]:
    """Standard deviations at hover: gyro_* (rad/s, ATTITUDE) and acc_* (m/s^2, HIGHRES_IMU)."""
    att = [m for t, m in _series(rec, "ATTITUDE") if t0 <= t <= t1]
    imu = [m for t, m in _series(rec, "HIGHRES_IMU") if t0 <= t <= t1]
    out = {f"gyro_{k[0]}": _std([m[k] for m in att]) for k in ("rollspeed", "pitchspeed", "yawspeed")}
    out.update({f"acc_{k[0]}": _std([m[k] for m in imu]) for k in ("xacc", "yacc", "zacc")})
    return out


def figures(rec: dict, hover_throttle: float | None = None) -> dict[str, float]:
    """All figures of merit of one record, flattened ('roll.t50_s', 'thrust_gain', ...)."""
    out: dict[str, float] = {}
    for name, axis, _ in STEPS:
        for k, v in rate_step(rec, name).items():
            out[f"{('roll', 'pitch', 'yaw')[axis]}.{k}"] = v
    out["thrust_gain"] = thrust_gain(rec)
    out["hover_throttle"] = rec.get("hover_trim", math.nan) if hover_throttle is None else hover_throttle
    out.update(noise(rec))
    return out


# Acceptance rules of the issue: name -> (kind, tolerance)
TOLERANCES: dict[str, tuple[str, float]] = {
    "t50_s": ("rel", 0.20), "t90_s": ("rel", 0.20), "overshoot": ("abs", 0.10),
    "thrust_gain": ("rel", 0.15), "hover_throttle": ("abs", 0.01),
    "gyro": ("ratio", 1.5), "acc": ("ratio", 1.5),
}


def tolerance_for(key: str) -> tuple[str, float] | None:
    leaf = key.split(".")[-1]
    if leaf in TOLERANCES:
        return TOLERANCES[leaf]
    pre = leaf.split("_")[0]
    return TOLERANCES.get(pre)


def compare(recorded: dict[str, float], simulated: dict[str, float]) -> list[tuple[str, float, float, bool]]:
    """(key, recorded, simulated, within tolerance) for every figure with a tolerance."""
    rows = []
    for k, r in recorded.items():
        tol = tolerance_for(k)
        if tol is None or k not in simulated:
            continue
        s = simulated[k]
        kind, v = tol
        if math.isnan(r) and math.isnan(s):
            ok = True       # e.g. PX4's yaw never reaches 90% within the step: neither does the sim
        elif not (math.isfinite(r) and math.isfinite(s)):
            ok = False
        elif kind == "rel":
            ok = abs(s - r) <= v * abs(r)
        elif kind == "abs":
            ok = abs(s - r) <= v
        else:
            ok = (r <= 1e-12 and s <= 1e-12) or (r > 0 and s > 0 and 1.0 / v <= s / r <= v)
        rows.append((k, r, s, ok))
    return rows


def simulate(autopilot: str, seed: int = 0, rec: dict | None = None, **overrides: Any) -> dict[str, Any]:
    """Replay a recording's setpoint events through the matching flavour, over MAVLink in lockstep.

    Like the recorder: take off under the autopilot's own control, enter OFFBOARD (PX4) or
    GUIDED_NOGPS with GUID_OPTIONS = 8 (ArduPilot), find the throttle that holds vz = 0 with a
    PI loop on LOCAL_POSITION_NED, then send the events (their thrust re-centred on that trim)
    as SET_ATTITUDE_TARGET type_mask 128 at 100 Hz. Returns a record like the recordings
    (`messages` with `t_s` = simulated receive time, `events`, `hover_trim`).
    """
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from sitl.server import SimVehicle

    rec = rec or load_recording(autopilot)
    sim = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(0.0, 0.0, 0.0), **overrides)
    gcs = mav.MAVLink(None, 255, 190)
    rx = mav.MAVLink(None, 0, 0)
    rx.robust_parsing = True
    out: list[dict] = []
    state = {"vz": 0.0}
    t_off = [0.0]
    keep = {"ATTITUDE", "HIGHRES_IMU", "LOCAL_POSITION_NED", "ATTITUDE_QUATERNION"}

    def run(dt: float, record: bool = False) -> None:
        for m in rx.parse_buffer(sim.advance(dt)) or []:
            typ = m.get_type()
            if typ == "LOCAL_POSITION_NED":
                state["vz"] = m.vz
                state["lpn"] = True
            if record and typ in keep:
                d = m.to_dict()
                d["t_s"] = round(sim.t_s - t_off[0], 4)
                out.append(d)

    def cmd(c: int, *p: float) -> None:
        pp = list(p) + [0.0] * (7 - len(p))
        sim.receive(mav.MAVLink_command_long_message(1, 1, c, 0, *pp).pack(gcs))
        run(0.02)

    def sp(rates: tuple[float, float, float], thrust: float) -> None:
        sim.receive(mav.MAVLink_set_attitude_target_message(
            sim._ms(), 1, 1, 128, [1.0, 0.0, 0.0, 0.0], rates[0], rates[1], rates[2], thrust).pack(gcs))

    for mid, us in ((mav.MAVLINK_MSG_ID_ATTITUDE, 4000), (mav.MAVLINK_MSG_ID_HIGHRES_IMU, 4000),
                    (mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 10000),
                    (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20000)):
        cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, us)
    while not state.get("lpn") and sim.t_s < 120.0:   # an autopilot whose EKF has no origin yet
        run(0.1)
    client_takeoff(autopilot, sim, gcs, cmd)
    run(6.0)
    hover_param = sim.params["MPC_THR_HOVER" if autopilot == "px4" else "MOT_THST_HOVER"]
    integ = 0.0
    for _ in range(150):        # 1.5 s of stream at the hover parameter before the mode switch
        sp((0.0, 0.0, 0.0), hover_param)
        run(0.01)
    cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6 if autopilot == "px4" else 20)   # OFFBOARD / GUIDED_NOGPS
    # trim search: PI on vz (NED, m/s) -> throttle, 8 s, then average the last 3 s
    hist = []
    for i in range(800):
        e = state["vz"]
        integ += 0.05 * e * 0.01
        trim_cmd = hover_param + integ + 0.08 * e
        sp((0.0, 0.0, 0.0), trim_cmd)
        run(0.01)
        if i >= 500:
            hist.append(trim_cmd)
    trim = sum(hist) / len(hist)
    for _ in range(100):
        sp((0.0, 0.0, 0.0), trim)
        run(0.01)
    t_off[0] = sim.t_s
    rec_trim = rec["hover_trim"]
    events = []
    ev = rec["events"]
    t_end = ev[-1]["t_s"] + ev[-1]["secs"]
    k = 0
    while True:
        t = sim.t_s - t_off[0]
        if t >= t_end:
            break
        while k + 1 < len(ev) and t >= ev[k + 1]["t_s"] - 1e-6:
            k += 1
        e = ev[k] if t >= ev[0]["t_s"] - 1e-6 else None
        rates = tuple(e["rates"]) if e else (0.0, 0.0, 0.0)
        thrust = (e["thrust"] - rec_trim + trim) if e else trim
        if e is not None and (not events or events[-1]["name"] != e["name"] or events[-1]["t_s"] != e["t_s"]):
            events.append({"name": e["name"], "rates": list(rates), "thrust": thrust,
                           "secs": e["secs"], "t_s": e["t_s"]})
        sp(rates, thrust)
        # 100 Hz, but land exactly on the next event's send time as the recorder did
        dt = 0.01
        if k + 1 < len(ev) and t < ev[k + 1]["t_s"] < t + dt - 1e-6:
            dt = ev[k + 1]["t_s"] - t
        elif e is None and t < ev[0]["t_s"] < t + dt - 1e-6:
            dt = ev[0]["t_s"] - t
        run(dt, record=True)
    return {"autopilot": autopilot, "hover_param": hover_param, "hover_trim": trim,
            "events": events, "messages": out, "sim": sim}
