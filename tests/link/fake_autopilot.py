"""A small fake autopilot speaking real MAVLink bytes, for link and runtime plumbing tests.

Not the project's SITL (sitl/ is): just enough PX4 / ArduCopter behaviour from AUTOPILOTS.md to
exercise the link and the state machine in lockstep: heartbeat + mode encoding, COMMAND_ACKs,
SET_MESSAGE_INTERVAL (ArduPilot denies p3 != 0, streams nothing until asked), parameters,
arming, the autopilot's own takeoff and hold (kinematic), OFFBOARD entry rules (PX4 needs ~1 s
of stream), rate setpoints (first-order rate loop, thrust along body -z), offboard-loss
failsafe (PX4 ~1 s -> RTL), and GUID_OPTIONS bit 3 for ArduPilot thrust.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

G = 9.80665


def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


class FakeAutopilot:
    def __init__(self, autopilot: str = "px4", start_pos_ned_m=(1.5, -1.0, 0.0), hover_norm: float | None = None,
                 hover_error: float = 0.0, guid_options: int = 0, sysid: int = 1):
        self.autopilot = autopilot
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.mav.robust_parsing = True
        self.t_s = 0.0
        self.pos = list(start_pos_ned_m)
        self.vel = [0.0, 0.0, 0.0]
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.rate = [0.0, 0.0, 0.0]
        self.armed = False
        self.crashed = False
        hover = hover_norm if hover_norm is not None else (0.5 if autopilot == "px4" else 0.39)
        self.params = {"MPC_THR_HOVER": hover, "MIS_TAKEOFF_ALT": 2.5, "COM_OF_LOSS_T": 1.0} if autopilot == "px4" \
            else {"MOT_THST_HOVER": hover, "GUID_OPTIONS": float(guid_options), "GUID_TIMEOUT": 3.0}
        self.true_hover = hover * (1.0 + hover_error)
        self.mode = "AUTO.LOITER" if autopilot == "px4" else "STABILIZE"
        self.intervals = {31: 0.02, 32: 1 / 30, 30: 0.01} if autopilot == "px4" else {}
        self.next_emit: dict[int, float] = {}
        self.next_hb = 0.0
        self.out = bytearray()
        self.sp = None            # (t, rates, thrust)
        self.sp_times: list[float] = []
        self.hold_target = list(self.pos)
        self.takeoff_alt = None
        self.received: list = []  # every message we got
        self.acks: list[tuple[int, int]] = []
        self.nan_attitude = False
        self.events: list[tuple[float, str]] = []
        self.bad_setpoints = 0  # non-finite or wrong type_mask SET_ATTITUDE_TARGETs seen
        self.frozen = False  # tests: hold the state as set, only time runs

    # ------------------------------------------------------------------ wire
    def _send(self, msg):
        self.out += msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256

    def receive(self, data: bytes) -> None:
        for m in self.mav.parse_buffer(data) or []:
            if m.get_msgId() < 0:
                continue
            self.received.append(m)
            self._handle(m)

    def _ack(self, cmd, result):
        self.acks.append((cmd, result))
        self._send(self.mav.command_ack_encode(cmd, result))

    def _px4_mode(self, name):
        main_sub = {"OFFBOARD": (6, 0), "AUTO.LOITER": (4, 3), "AUTO.TAKEOFF": (4, 2), "AUTO.LAND": (4, 6),
                    "AUTO.RTL": (4, 5), "POSCTL": (3, 0), "ALTCTL": (2, 0)}[name]
        return (main_sub[1] << 24) | (main_sub[0] << 16)

    AP = {"STABILIZE": 0, "ALT_HOLD": 2, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "GUIDED_NOGPS": 20}

    def _set_mode(self, name):
        if name != self.mode:
            self.events.append((self.t_s, f"mode {self.mode} -> {name}"))
        self.mode = name
        if name not in ("OFFBOARD", "GUIDED_NOGPS"):
            self.hold_target = list(self.pos)

    def pilot_set_mode(self, name):
        self._set_mode(name)

    def _handle(self, m):
        t = m.get_type()
        if t == "COMMAND_LONG":
            c = m.command
            if c == 511:
                if self.autopilot == "ardupilot" and m.param3 != 0:
                    return self._ack(c, 2)
                self.intervals[int(m.param1)] = m.param2 * 1e-6
                return self._ack(c, 0)
            if c == 176:
                if self.autopilot == "px4":
                    main, sub = int(m.param2), int(m.param3)
                    inv = {(6, 0): "OFFBOARD", (4, 3): "AUTO.LOITER", (4, 6): "AUTO.LAND", (4, 5): "AUTO.RTL", (3, 0): "POSCTL"}
                    name = inv.get((main, sub))
                    if name is None:
                        return self._ack(c, 2)
                    if name == "OFFBOARD" and self.armed:
                        recent = [x for x in self.sp_times if x > self.t_s - 1.0]
                        if len(recent) < 40:
                            return self._ack(c, 1)
                else:
                    inv = {v: k for k, v in self.AP.items()}
                    name = inv.get(int(m.param2))
                    if name is None:
                        return self._ack(c, 2)
                self._set_mode(name)
                return self._ack(c, 0)
            if c == 400:
                if m.param1 == 1:
                    if self.autopilot == "px4" and self.mode == "OFFBOARD" and not self.sp_times:
                        return self._ack(c, 1)
                    self.armed = True
                else:
                    self.armed = False
                return self._ack(c, 0)
            if c == 22:
                if not self.armed:
                    return self._ack(c, 1)
                if self.autopilot == "px4":
                    self.takeoff_alt = self.params["MIS_TAKEOFF_ALT"]
                    self._set_mode("AUTO.TAKEOFF")
                else:
                    if self.mode != "GUIDED":
                        return self._ack(c, 4)
                    self.takeoff_alt = m.param7
                self.hold_target = [self.pos[0], self.pos[1], -self.takeoff_alt]
                return self._ack(c, 0)
            return self._ack(c, 3)
        if t == "PARAM_REQUEST_READ":
            name = m.param_id
            if name in self.params:
                self._send(self.mav.param_value_encode(name.encode(), self.params[name], 9, len(self.params), 0))
        elif t == "PARAM_SET":
            name = m.param_id
            if name in self.params:
                self.params[name] = m.param_value
                self._send(self.mav.param_value_encode(name.encode(), self.params[name], 9, len(self.params), 0))
        elif t == "SET_ATTITUDE_TARGET":
            vals = (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust)
            if m.type_mask != 128 or not all(math.isfinite(v) for v in vals):
                self.bad_setpoints += 1
                return
            if self.autopilot == "ardupilot" and self.mode not in ("GUIDED", "GUIDED_NOGPS"):
                return  # silently ignored
            self.sp = (self.t_s, vals[:3], vals[3])
            self.sp_times.append(self.t_s)
            del self.sp_times[:-200]

    # ------------------------------------------------------------------ physics
    def _offboard_active(self):
        if self.sp is None or not self.armed:
            return False
        if self.autopilot == "px4":
            return self.mode == "OFFBOARD"
        return self.mode in ("GUIDED", "GUIDED_NOGPS") and self.t_s - self.sp[0] < self.params["GUID_TIMEOUT"] \
            and self.takeoff_alt is None

    def _step(self, dt):
        self.t_s += dt
        if self.frozen:
            return
        if self.autopilot == "px4" and self.mode == "OFFBOARD" and self.armed:
            last = self.sp[0] if self.sp else -1e9
            if self.t_s - last > self.params["COM_OF_LOSS_T"]:
                self.events.append((self.t_s, "failsafe: no offboard signal"))
                self._set_mode("AUTO.RTL")
                self.hold_target = [self.pos[0], self.pos[1], 0.0]
        if self._offboard_active():
            _, rsp, th = self.sp
            if self.autopilot == "ardupilot" and not int(self.params["GUID_OPTIONS"]) & 8:
                th = self.true_hover + (th - 0.5) * 0.5  # climb-rate meaning: roughly
            a = dt / 0.03
            for i in range(3):
                self.rate[i] += (rsp[i] - self.rate[i]) * min(1.0, a)
            w = self.rate
            dq = _qmul(self.q, (0.0, 0.5 * w[0] * dt, 0.5 * w[1] * dt, 0.5 * w[2] * dt))
            q = tuple(self.q[i] + dq[i] for i in range(4))
            n = math.sqrt(sum(c * c for c in q))
            self.q = tuple(c / n for c in q)
            qw, qx, qy, qz = self.q
            bz = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))  # R e3
            acc = G * th / self.true_hover
            for i in range(3):
                self.vel[i] += (-bz[i] * acc + (G if i == 2 else 0.0)) * dt
        else:
            # the autopilot's own position hold / takeoff / land: kinematic, level
            self.q = (1.0, 0.0, 0.0, 0.0)
            self.rate = [0.0, 0.0, 0.0]
            if self.armed:
                for i in range(3):
                    self.vel[i] = max(-1.5, min(1.5, 1.5 * (self.hold_target[i] - self.pos[i])))
                if self.takeoff_alt is not None and abs(self.pos[2] + self.takeoff_alt) < 0.05:
                    self.takeoff_alt = None
                    if self.autopilot == "px4":
                        self._set_mode("AUTO.LOITER")
            else:
                self.vel = [0.0, 0.0, 0.0]
        for i in range(3):
            self.pos[i] += self.vel[i] * dt
        if self.pos[2] > 0.0:
            if self.vel[2] > 2.0:
                self.crashed = True
            self.pos[2] = 0.0
            self.vel[2] = 0.0
            if self.mode in ("AUTO.RTL", "AUTO.LAND", "LAND", "RTL"):
                self.armed = False

    def _emit(self):
        t = self.t_s
        ms = int(t * 1000)
        base = 1 | (128 if self.armed else 0)
        if t >= self.next_hb:
            self.next_hb = t + 1.0
            if self.autopilot == "px4":
                self._send(self.mav.heartbeat_encode(2, 12, base, self._px4_mode(self.mode), 4))
            else:
                self._send(self.mav.heartbeat_encode(2, 3, base, self.AP[self.mode], 4))
        for mid, period in self.intervals.items():
            if period <= 0:
                continue
            if t + 1e-9 >= self.next_emit.get(mid, 0.0):
                self.next_emit[mid] = max(self.next_emit.get(mid, 0.0) + period, t)
                if mid == 31:
                    q = (float("nan"),) * 4 if self.nan_attitude else self.q
                    self._send(self.mav.attitude_quaternion_encode(ms, *q, *self.rate))
                elif mid == 32:
                    self._send(self.mav.local_position_ned_encode(ms, *self.pos, *self.vel))
                elif mid == 245:
                    self._send(self.mav.extended_sys_state_encode(0, 2 if self.pos[2] < -0.05 else 1))

    def advance(self, dt_s: float) -> bytes:
        n = max(1, int(round(dt_s / 0.0025)))
        for _ in range(n):
            self._step(dt_s / n)
            self._emit()
        out = bytes(self.out)
        self.out.clear()
        return out

    @property
    def truth(self):
        from types import SimpleNamespace
        return SimpleNamespace(pos_ned_m=tuple(self.pos), vel_ned_m_s=tuple(self.vel), q_wxyz=self.q,
                               rate_frd_rad_s=tuple(self.rate))

    @property
    def landed(self):
        return self.pos[2] > -0.05

    @property
    def mode_name(self):
        return self.mode
