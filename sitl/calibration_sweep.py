"""Frequency response of the rate loops: the sine sweep of sitl/data/sysid/*-sweep.json.gz, flown
against a SITL flavour the way the recording client flew the real autopilot, and ONE sine-fit
analysis for both.

A sweep "record" (recorded or simulated) is a dict:
  events:   [{"axis": 0 roll | 1 pitch, "f_hz", "amp" (rad/s), "t_start_s", "n" (setpoints)}]
  sent:     [[t_s, roll_rate, pitch_rate, yaw_rate (rad/s, FRD), throttle 0..1]] by SEND time
  attitude: [[t_s, rollspeed, pitchspeed, yawspeed (rad/s), roll, pitch (rad)]] by RECEIVE time
Times are seconds on the client's clock (recorded: wall clock minus the first send; simulated:
SITL time minus the first sweep setpoint). The client: SET_ATTITUDE_TARGET type_mask 128 at
100 Hz, rate = amp sin(2 pi f (t - t_start)) on one axis plus a weak level-keeping feedback
(roll/pitch rate = -3 x angle, yaw rate = -yawspeed), throttle = trim + a vertical-speed PI.
Each excitation lasts whole cycles, at least 3 cycles and at least 3 s (what the recording
holds; its README says "or 1 s"), with 0.8 s of level flight after it.

Analysis (`analyse`): least-squares fit of (sin, cos, offset) at f to the measured rate (by
receive time) and to the rate setpoint actually sent (by send time), over all cycles but the
first; gain = |measured| / |sent|, phase = arg(measured) - arg(sent) (deg, negative = lag),
delay = -phase / (360 f).
"""

from __future__ import annotations

import gzip
import json
import math
import os
from typing import Any

import numpy as np

from sitl.calibration import DATA_DIR, client_takeoff

SWEEP_RECORDINGS = {"px4": "px4-1.18-sih-sweep.json.gz", "ardupilot": "arducopter-4.7dev-sweep.json.gz"}
FREQS_HZ = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)
AMP_RAD_S = 0.4
SETPOINT_HZ = 100
GAP_S = 0.8
LEVEL_GAIN_1_S = 3.0
# the acceptance rule, per frequency
GAIN_TOL = 0.1
PHASE_TOL_DEG = 5.0


def n_setpoints(f_hz: float) -> int:
    """Setpoints of one excitation: whole cycles, >= 3 cycles and >= 3 s (as recorded)."""
    cycles = max(3, math.floor(3.0 * f_hz + 1e-9))
    return int(round(cycles / f_hz * SETPOINT_HZ))


def schedule(freqs_hz: tuple[float, ...] = FREQS_HZ, axes: tuple[int, ...] = (0, 1)) -> list[dict]:
    """The excitations in flight order: roll at every frequency, then pitch."""
    return [{"axis": a, "f_hz": f, "amp": AMP_RAD_S, "n": n_setpoints(f)} for a in axes for f in freqs_hz]


def compact(raw: dict[str, Any]) -> dict[str, Any]:
    """A shared/sysid sweep file (`sent`, `events` with wall_start, `messages` with `_wall`) as a
    record (see module docstring), times relative to the first setpoint sent."""
    t0 = raw["sent"][0][0]
    att = [m for m in raw["messages"] if m["mavpackettype"] == "ATTITUDE"]
    return {
        "autopilot": raw.get("autopilot"),
        "hover_thrust_trim": raw.get("hover_thrust_trim"),
        "events": [{"axis": e["axis"], "f_hz": e["f_hz"], "amp": e["amp"],
                    "t_start_s": round(e["wall_start"] - t0, 6), "n": e["n"]} for e in raw["events"]],
        "sent": [[round(s[0] - t0, 6)] + [round(v, 6) for v in s[1:]] for s in raw["sent"]],
        "attitude": [[round(m["_wall"] - t0, 6), round(m["rollspeed"], 6), round(m["pitchspeed"], 6),
                      round(m["yawspeed"], 6), round(m["roll"], 6), round(m["pitch"], 6)] for m in att],
    }


def load_sweep(autopilot: str, path: str | None = None) -> dict[str, Any]:
    """The recorded sweep of one flavour (the compact copy in sitl/data/sysid unless `path`,
    which may also be an original file with `messages`)."""
    with gzip.open(path or os.path.join(DATA_DIR, SWEEP_RECORDINGS[autopilot]), "rt") as f:
        raw = json.load(f)
    return compact(raw) if "messages" in raw else raw


def _phasor(t: np.ndarray, y: np.ndarray, f_hz: float) -> complex:
    """Least-squares a sin + b cos + c at f: returns a + i b (amplitude and phase of the sine)."""
    w = 2.0 * math.pi * f_hz * t
    a = np.column_stack([np.sin(w), np.cos(w), np.ones_like(w)])
    c = np.linalg.lstsq(a, y, rcond=None)[0]
    return complex(c[0], c[1])


def analyse(rec: dict[str, Any], skip_cycles: int = 1) -> list[dict[str, float]]:
    """Gain, phase (deg) and delay (s) of every excitation of a record, in its order."""
    sent = np.asarray(rec["sent"], dtype=float)
    att = np.asarray(rec["attitude"], dtype=float)
    out = []
    for e in rec["events"]:
        f, ax, t0 = e["f_hz"], e["axis"], e["t_start_s"]
        a, b = t0 + skip_cycles / f, t0 + e["n"] / SETPOINT_HZ
        ms = (sent[:, 0] >= a) & (sent[:, 0] < b)
        ma = (att[:, 0] >= a) & (att[:, 0] < b)
        u = _phasor(sent[ms, 0] - t0, sent[ms, 1 + ax], f)
        y = _phasor(att[ma, 0] - t0, att[ma, 1 + ax], f)
        h = y / u
        ph = math.degrees(math.atan2(h.imag, h.real))
        out.append({"axis": ax, "f_hz": f, "gain": abs(h), "phase_deg": ph, "delay_s": -ph / (360.0 * f)})
    return out


def compare(recorded: list[dict], ours: list[dict]) -> list[dict[str, Any]]:
    """Per excitation: recorded and our gain/phase, differences, and the issue's verdict."""
    rows = []
    for r in recorded:
        o = next((x for x in ours if x["axis"] == r["axis"] and abs(x["f_hz"] - r["f_hz"]) < 1e-9), None)
        if o is None:
            continue
        dg = o["gain"] - r["gain"]
        dp = (o["phase_deg"] - r["phase_deg"] + 180.0) % 360.0 - 180.0
        rows.append({"axis": r["axis"], "f_hz": r["f_hz"], "rec_gain": r["gain"], "rec_phase": r["phase_deg"],
                     "gain": o["gain"], "phase": o["phase_deg"], "d_gain": dg, "d_phase": dp,
                     "ok": abs(dg) <= GAIN_TOL and abs(dp) <= PHASE_TOL_DEG})
    return rows


def fly_sweep(autopilot: str, seed: int = 0, events: list[dict] | None = None,
              **overrides: Any) -> dict[str, Any]:
    """Fly the sweep against SimVehicle over MAVLink bytes in lockstep and return its record.

    Hover at 2.5 m under the autopilot's own takeoff, stream setpoints, switch to OFFBOARD (PX4)
    or GUIDED_NOGPS with GUID_OPTIONS = 8 (ArduPilot), settle 3 s on the level-keeping and
    vertical-speed loops, then the excitations of `events` (default: `schedule()`). ATTITUDE is
    requested at 250 Hz as the recorder did; the SITL is advanced in 1 ms slices so a message's
    receive time is the instant it was sent, as on a loopback socket."""
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from sitl.server import SimVehicle

    sim = SimVehicle(autopilot, seed=seed, start_pos_ned_m=(0.0, 0.0, 0.0), **overrides)
    gcs = mav.MAVLink(None, 255, 190)
    rx = mav.MAVLink(None, 0, 0)
    rx.robust_parsing = True
    st = {"vz": 0.0, "att": (0.0,) * 6, "t0": 0.0}
    att: list[list[float]] = []
    sent: list[list[float]] = []

    def run(dt_s: float, record: bool) -> None:
        for _ in range(int(round(dt_s * 1000))):
            for m in rx.parse_buffer(sim.advance(0.001)) or []:
                typ = m.get_type()
                if typ == "ATTITUDE":
                    st["att"] = (m.rollspeed, m.pitchspeed, m.yawspeed, m.roll, m.pitch)
                    if record:
                        att.append([round(sim.t_s - st["t0"], 6), *st["att"]])
                elif typ == "LOCAL_POSITION_NED":
                    st["vz"] = m.vz
                    st["lpn"] = True

    def cmd(c: int, *p: float) -> None:
        sim.receive(mav.MAVLink_command_long_message(1, 1, c, 0, *(list(p) + [0.0] * (7 - len(p)))).pack(gcs))
        run(0.02, False)

    def sp(rates: tuple[float, float, float], thrust: float, record: bool) -> None:
        sim.receive(mav.MAVLink_set_attitude_target_message(
            0, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], rates[0], rates[1], rates[2], thrust).pack(gcs))
        if record:
            sent.append([round(sim.t_s - st["t0"], 6), *rates, thrust])
        run(1.0 / SETPOINT_HZ, record)

    cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 4000)
    cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20000)
    while "lpn" not in st and sim.t_s < 120.0:     # an autopilot whose EKF has no origin yet
        run(0.1, False)
    client_takeoff(autopilot, sim, gcs, cmd)
    run(6.0, False)
    hover = sim.params["MPC_THR_HOVER" if autopilot == "px4" else "MOT_THST_HOVER"]
    for _ in range(150):
        sp((0.0, 0.0, 0.0), hover, False)
    cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6 if autopilot == "px4" else 20)   # OFFBOARD / GUIDED_NOGPS
    integ = [0.0]

    def level(extra_axis: int = -1, extra: float = 0.0, record: bool = False) -> None:
        a = st["att"]
        r = [-LEVEL_GAIN_1_S * a[3], -LEVEL_GAIN_1_S * a[4], -a[2]]
        if extra_axis >= 0:
            r[extra_axis] += extra
        vz = st["vz"]                       # NED: positive = sinking -> more throttle
        integ[0] += 0.05 * vz / SETPOINT_HZ
        sp((r[0], r[1], r[2]), hover + integ[0] + 0.08 * vz, record)

    for _ in range(300):
        level()
    st["t0"] = sim.t_s
    out_events = []
    for e in events if events is not None else schedule():
        t_start = round(sim.t_s - st["t0"], 6)
        out_events.append({"axis": e["axis"], "f_hz": e["f_hz"], "amp": e["amp"], "t_start_s": t_start, "n": e["n"]})
        for i in range(e["n"]):
            level(e["axis"], e["amp"] * math.sin(2.0 * math.pi * e["f_hz"] * i / SETPOINT_HZ), True)
        for _ in range(int(round(GAP_S * SETPOINT_HZ))):
            level(record=True)
    return {"autopilot": autopilot, "hover_thrust_trim": hover + integ[0], "events": out_events,
            "sent": sent, "attitude": att, "sim": sim}


def table(rows_by_flavour: dict[str, list[dict]]) -> str:
    """Markdown table: f, recorded gain/phase, ours, differences, verdict, per flavour and axis."""
    lines = ["| flavour | axis | f (Hz) | recorded gain / phase | ours gain / phase | d gain | d phase | ok |",
             "|---|---|---|---|---|---|---|---|"]
    for name, rows in rows_by_flavour.items():
        for r in rows:
            lines.append(f"| {name} | {('roll', 'pitch')[r['axis']]} | {r['f_hz']:g} | "
                         f"{r['rec_gain']:.2f} / {r['rec_phase']:.1f} | {r['gain']:.2f} / {r['phase']:.1f} | "
                         f"{r['d_gain']:+.2f} | {r['d_phase']:+.1f} | {'yes' if r['ok'] else 'NO'} |")
    return "\n".join(lines)


def oscillation(t_s: list[float], y: list[float], f_lo_hz: float = 0.3,
                f_hi_hz: float = 5.0) -> tuple[float, float]:
    """Dominant oscillation of a signal (e.g. a body rate, rad/s) sampled at times t_s (s):
    (frequency of the largest Hann-windowed spectral peak in [f_lo, f_hi] Hz, amplitude of the
    signal band-passed to 0.7..1.3 x that frequency, as sqrt(2) x its RMS: the sine amplitude).
    Resampled to 100 Hz first, mean removed. Used alike on a flight log and on a SITL flight."""
    t = np.asarray(t_s, dtype=float)
    tt = np.arange(t[0], t[-1], 0.01)
    yy = np.interp(tt, t, np.asarray(y, dtype=float))
    yy -= yy.mean()
    f = np.fft.rfftfreq(len(yy), 0.01)
    spec = np.abs(np.fft.rfft(yy * np.hanning(len(yy))))
    band = (f >= f_lo_hz) & (f <= f_hi_hz)
    fp = float(f[band][np.argmax(spec[band])])
    full = np.fft.rfft(yy)
    full[(f < 0.7 * fp) | (f > 1.3 * fp)] = 0.0
    return fp, float(math.sqrt(2.0) * np.fft.irfft(full, len(yy)).std())
