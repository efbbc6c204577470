"""The project's flight-log format: one JSON array per line, written as it goes.

A log is a folder holding `flight.jsonl` (this format) and `mavlink.tlog` (raw MAVLink as
pymavlink writes it). Every line of flight.jsonl is a JSON array whose first element names the
record kind; floats are written with repr(), so they read back bit for bit (NaN and
infinities as JSON's NaN / Infinity, which Python's json module reads). Line-oriented so a
crash loses at most the line being written.

Clocks (one time base, version 2):
  t       VEHICLE time: the autopilot's boot clock (s), as its telemetry stamps samples. Every
          record's `t` is on it; for records made on the host (transitions, failsafes, hold
          commands) it is the vehicle time of the newest sample when it happened (a hold under
          stale telemetry: that sample's time plus the host time elapsed since it arrived);
          null only before the first sample (e.g. the connect -> telemetry transition).
  t_host  HOST time: the runner's one clock (s, arbitrary origin): simulated time in
          lockstep, time.monotonic() in real time. Timeouts are measured on it.
  t_servo seconds since servo engagement (host clock), null before it.
  wall_time_s  Unix time (s), only in hdr/end. mavlink.tlog stamps are Unix microseconds:
          the host clock anchored to Unix time at the first packet.

Kinds (vectors are lists; frames as in offboard/types.py):

  ["hdr", {"format": "offboard-log", "version": 2, "config": {...}, "meta": {...},
           "wall_time_s": unix seconds}]                              first line
  ["o", t, [qw,qx,qy,qz], [p,q,r] rad/s FRD, [vn,ve,vd] m/s NED,
        bearings [[x,y,z], ...] FRD | null, pos [n,e,d] m | null, accel [x,y,z] FRD m/s^2 | null,
        t_host | null, [t_capture, [[n,e,d] | null, ...] NED]]       (version 1: no t_host;
        the last element only where the bearings came from a camera frame with a latency)
  ["s", t, d1, d2, d3, d4, L, u_n, udot_n_s, [w1,w2,w3] rad/s^2, v_n_s2,
        hover_thrust_norm, thrust_gain_n_per_norm, saturation bitmask, extra {} ]
  ["c", t, [p,q,r] rad/s FRD setpoint, thrust_norm 0..1]
  ["r", t_obs | null, hover_thrust_norm | null, thrust_n | null]   Controller.reset happened
  ["hs", t, hover_thrust_norm]                                      Controller.set_hover_seed
  ["tr", t | null, from_state, to_state, reason, t_host]            written when it happens
  ["fs", t | null, kind, action, message, t_host, t_servo | null]   written when it happens
  ["fi", t | null, fault 'KIND@T[:DUR]', 'start' | 'end', t_host, t_servo]  injected (sim --fault), as it happens
  ["end", {"summary": {...}, "wall_time_s": unix seconds}]         last line of a clean close

Version 1 logs (no t_host in o/tr/fs; tr/fs stamped on the host clock, fs relative to
engagement once engaged) still read: RECORD_LENS lists the lengths accepted per kind.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from offboard.errors import LogError
from offboard.types import Command, ControllerStatus, Observation


class LogTruncated(LogError):
    """The log ends inside a record (a crash or a cut copy): everything before it is good."""


def read_log_bytes(path: Path) -> bytes:
    """The whole file; a LogError naming it (offset 0) when it cannot be read."""
    try:
        return path.read_bytes()
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc.strerror}", 0) from None


def damage(err: LogError | None) -> dict | None:
    """A reader's error as replay and plot report it: {'message', 'offset', 'kind':
    'truncated' | 'corrupt'} (None: the log read to its end)."""
    return None if err is None else {"message": str(err), "offset": err.offset,
                                     "kind": "truncated" if isinstance(err, LogTruncated) else "corrupt"}


FORMAT_NAME = "offboard-log"
FORMAT_VERSION = 2
FLIGHT_FILE = "flight.jsonl"
TLOG_FILE = "mavlink.tlog"

def _fix_nonfinite(body: str) -> str:
    """repr() writes nan/inf; JSON (as Python's json reads it) wants NaN/Infinity. Float
    reprs and `null` never contain an 'a' or an 'i', so callers test for those first (cheap)."""
    return body.replace("nan", "NaN").replace("inf", "Infinity")


def _v3(v) -> str:
    return f"[{v[0]!r},{v[1]!r},{v[2]!r}]"


def encode_observation(o: Observation) -> str:
    q, w, v = o.q_wxyz, o.rate_frd_rad_s, o.vel_ned_m_s
    b = o.bearings_frd
    bs = "null" if b is None else "[" + ",".join([f"[{x[0]!r},{x[1]!r},{x[2]!r}]" for x in b]) + "]"
    p = "null" if o.pos_ned_m is None else _v3(o.pos_ned_m)
    a = "null" if o.accel_frd_m_s2 is None else _v3(o.accel_frd_m_s2)
    th = "null" if o.t_host_s is None else repr(o.t_host_s)
    c = o.bearings_capture
    cap = "" if c is None else (f",[{c[0]!r},["
                                + ",".join(["null" if x is None else f"[{x[0]!r},{x[1]!r},{x[2]!r}]" for x in c[1]])
                                + "]]")
    body = (f'{o.t_s!r},[{q[0]!r},{q[1]!r},{q[2]!r},{q[3]!r}],[{w[0]!r},{w[1]!r},{w[2]!r}],'
            f'[{v[0]!r},{v[1]!r},{v[2]!r}],{bs},{p},{a},{th}{cap}]\n')
    if "a" in body or "i" in body:
        body = _fix_nonfinite(body)
    return '["o",' + body


def encode_status(s: ControllerStatus) -> str:
    d1, d2, d3, d4, w = s.delta1, s.delta2, s.delta3, s.delta4, s.w_rad_s2
    body = (f'{s.t_s!r},[{d1[0]!r},{d1[1]!r},{d1[2]!r}],[{d2[0]!r},{d2[1]!r},{d2[2]!r}],'
            f'[{d3[0]!r},{d3[1]!r},{d3[2]!r}],[{d4[0]!r},{d4[1]!r},{d4[2]!r}],{s.L!r},'
            f'{s.u_n!r},{s.udot_n_s!r},[{w[0]!r},{w[1]!r},{w[2]!r}],{s.v_n_s2!r},'
            f'{s.hover_thrust_norm!r},{s.thrust_gain_n_per_norm!r},{int(s.saturation)}')
    if "a" in body or "i" in body:
        body = _fix_nonfinite(body)
    extra = json.dumps(s.extra, default=repr) if s.extra else "{}"
    return '["s",' + body + "," + extra + "]\n"


def encode_command(c: Command) -> str:
    w = c.rate_frd_rad_s
    body = f'{c.t_s!r},[{w[0]!r},{w[1]!r},{w[2]!r}],{c.thrust_norm!r}]\n'
    if "a" in body or "i" in body:
        body = _fix_nonfinite(body)
    return '["c",' + body


def encode_other(kind: str, *fields: Any) -> str:
    """Rare records (header, transitions, failsafes): plain json.dumps (floats as repr)."""
    return json.dumps([kind, *fields], default=_json_default) + "\n"


def _json_default(x: Any) -> Any:
    if isinstance(x, tuple):
        return list(x)
    if hasattr(x, "item"):  # numpy scalars
        return x.item()
    return repr(x)


# ---- decoding --------------------------------------------------------------------------

def decode_observation(r: list) -> Observation:
    # map(float, ...) keeps the types exact even if a writer passed ints; it runs in C
    b = r[5]
    return Observation(
        float(r[1]), tuple(map(float, r[2])), tuple(map(float, r[3])), tuple(map(float, r[4])),  # type: ignore[arg-type]
        None if b is None else tuple([tuple(map(float, x)) for x in b]),  # type: ignore[arg-type]
        None if r[6] is None else tuple(map(float, r[6])),  # type: ignore[arg-type]
        None if r[7] is None else tuple(map(float, r[7])),  # type: ignore[arg-type]
        None if len(r) < 9 or r[8] is None else float(r[8]),
        None if len(r) < 10 or r[9] is None else
        (float(r[9][0]), tuple([None if x is None else tuple(map(float, x)) for x in r[9][1]])),  # type: ignore[misc]
    )


def decode_status(r: list) -> ControllerStatus:
    return ControllerStatus(float(r[1]), tuple(map(float, r[2])), tuple(map(float, r[3])),  # type: ignore[arg-type]
                            tuple(map(float, r[4])), tuple(map(float, r[5])), float(r[6]), float(r[7]),  # type: ignore[arg-type]
                            float(r[8]), tuple(map(float, r[9])), float(r[10]), float(r[11]), float(r[12]),  # type: ignore[arg-type]
                            int(r[13]), dict(r[14]) if isinstance(r[14], dict) else {})


def decode_command(r: list) -> Command:
    return Command(float(r[1]), tuple(map(float, r[2])), float(r[3]))  # type: ignore[arg-type]


# record lengths (items incl. the kind) each kind may have: version 2 first, then version 1; an
# observation of a camera with a latency carries its frame's capture as a tenth item
RECORD_LENS = {"o": (9, 8, 10), "s": (15,), "c": (4,), "r": (4,), "hs": (3,), "tr": (6, 5), "fs": (7, 5), "fi": (6,),
               "hdr": (2,), "end": (2,)}


def same_float(a: float, b: float) -> bool:
    """Bit-for-bit equality that also calls NaN equal to NaN (the hold status carries L=NaN)."""
    return a == b or (math.isnan(a) and math.isnan(b))
