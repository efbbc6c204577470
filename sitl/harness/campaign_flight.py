"""One campaign flight: a scenario flown by one law on the in-process SITL, in lockstep.

The same loop for every law: take off with the autopilot to the scenario's start, stream the
law's hold setpoint to establish the offboard signal, engage (PX4 OFFBOARD; ArduPilot stays in
GUIDED), then every 1 / control_rate s: advance the SITL, pass its telemetry through the
scenario's latency and drop-outs, build an Observation from the newest telemetry (attitude,
rates, velocity, position estimate, IMU) with the camera's bearings of the true pose, step the
law and send its message. Safety gate as the product's: telemetry older than the configured
timeout, or no target, -> the law's hold. Judged by SITL truth against the true goal (the pad
centre + the configured desired position), never by the estimate.
Frames: NED (pad centre at the origin), FRD; m, s, rad unless named deg.
"""

from __future__ import annotations

import math
import random
from collections import deque

from pymavlink.dialects.v20 import ardupilotmega as mav

from offboard.config import Config, load_config
from offboard.frames import euler_to_quat, tilt_rad
from offboard.types import Observation
from sitl.harness.campaign_laws import make_law
from sitl.harness.campaign_scenario import PerturbedCamera, Scenario
from sitl.server import SimVehicle

SERVO_S = 20.0           # servo time per flight (s): the default scenario settles in < 8 s; slower laws get time
SUCCESS_TOL_M = 0.10     # success: true final error below this, no crash, still engaged
OFFBOARD_MODES = ("OFFBOARD", "GUIDED", "GUIDED_NOGPS")
G_MS2 = 9.80665


class _Telemetry:
    """The newest decoded telemetry (vehicle time, s)."""

    def __init__(self):
        self.dec = mav.MAVLink(None, 0, 0)
        self.dec.robust_parsing = True
        self.q = self.rates = self.vel = self.pos = self.acc = None
        self.t_att = -1.0
        self.acks: dict[int, int] = {}

    def feed(self, data: bytes) -> None:
        for m in self.dec.parse_buffer(data) or []:
            t = m.get_type()
            if t == "ATTITUDE_QUATERNION":
                self.q = (m.q1, m.q2, m.q3, m.q4)
                self.rates = (m.rollspeed, m.pitchspeed, m.yawspeed)
                self.t_att = m.time_boot_ms / 1000.0
            elif t == "LOCAL_POSITION_NED":
                self.pos, self.vel = (m.x, m.y, m.z), (m.vx, m.vy, m.vz)
            elif t == "HIGHRES_IMU":
                self.acc = (m.xacc, m.yacc, m.zacc)
            elif t == "SCALED_IMU":
                self.acc = (m.xacc * G_MS2 / 1000.0, m.yacc * G_MS2 / 1000.0, m.zacc * G_MS2 / 1000.0)
            elif t == "COMMAND_ACK":
                self.acks[m.command] = m.result


class _Wire:
    """Vehicle -> controller bytes with a latency and drop-out windows (seeded)."""

    def __init__(self, scn: Scenario):
        self.latency = scn.latency_s
        self.q: deque[tuple[float, bytes]] = deque()
        self.rng = random.Random(scn.seed + 2)
        self.p_per_s, self.len_s = scn.dropout_per_s, scn.dropout_len_s
        self.drop_until = -1.0
        self.active = False
        self.dropouts = 0

    def push(self, t: float, data: bytes, dt: float) -> None:
        if self.active and t >= self.drop_until and self.rng.random() < self.p_per_s * dt:
            self.drop_until = t + self.len_s
            self.dropouts += 1
        if data and not (self.active and t < self.drop_until):
            self.q.append((t + self.latency, data))

    def due(self, t: float) -> bytes:
        out = bytearray()
        while self.q and self.q[0][0] <= t + 1e-9:
            out += self.q.popleft()[1]
        return bytes(out)


class Flight:
    def __init__(self, scn: Scenario, controller: str, cfg: Config | None = None, servo_s: float = SERVO_S):
        self.scn, self.name, self.servo_s = scn, controller, servo_s
        self.cfg = cfg or load_config(None, autopilot=scn.autopilot)
        c = self.cfg
        over = dict(wind_ned_m_s=scn.wind_ned_m_s, gust_std_m_s=scn.gust_std_m_s)
        # what the product's prepare_offboard sets: ArduPilot thrust as throttle (GUID_OPTIONS bit 3)
        params = {"MIS_TAKEOFF_ALT": scn.start_height_m} if scn.autopilot == "px4" else {"GUID_OPTIONS": 8}
        self.sim = SimVehicle(scn.autopilot, seed=scn.seed, start_pos_ned_m=(scn.start_n_m, scn.start_e_m, 0.0),
                              params=params, boot_position_delay_s=0.0, **over)
        self.sim.vehicle.body.set_state(q_wxyz=euler_to_quat(0.0, 0.0, math.radians(scn.yaw_deg)))
        self.enc = mav.MAVLink(None, 255, 190)
        self.tel = _Telemetry()
        self.wire = _Wire(scn)
        self.poses: deque = deque()
        self.camera = PerturbedCamera(c.target.points_m, c.camera.fov_deg, scn)
        self.goal_ned = tuple(c.desired.position_m)     # true goal: pad centre (origin) + desired
        model = [tuple(v * scn.marker_scale for v in p) for p in c.target.points_m]
        taught_q = (1.0, 0.0, 0.0, 0.0)
        taught = None
        if scn.goal == "taught":
            teacher = PerturbedCamera(c.target.points_m, c.camera.fov_deg, scn, noise=False)
            taught = teacher.observe(self.goal_ned, taught_q)
        hover = self.sim.params.get("MPC_THR_HOVER", self.sim.params.get("MOT_THST_HOVER", 0.5))
        self.law = make_law(controller, c, hover, model, scn.depth_factor, taught, taught_q)

    # --- plumbing ------------------------------------------------------------------------
    def send(self, msg) -> None:
        self.sim.receive(msg.pack(self.enc))

    def cmd(self, command: int, *p: float) -> None:
        pp = list(p) + [0.0] * (7 - len(p))
        self.send(mav.MAVLink_command_long_message(1, 1, command, 0, *pp))

    def run(self, dt: float) -> float:
        t = self.sim.t_s
        self.wire.push(t + dt, self.sim.advance(dt), dt)
        self.tel.feed(self.wire.due(self.sim.t_s))
        return self.sim.t_s

    def observation(self) -> Observation | None:
        """The newest telemetry with the camera's bearings of the true pose at the same delay
        (the scenario's latency is the whole sensing chain's: image and telemetry arrive
        together, as a synchronised companion computer pairs them)."""
        tel = self.tel
        if tel.q is None or tel.vel is None:
            return None
        poses = self.poses
        tr = self.sim.truth
        poses.append((self.sim.t_s, tr.pos_ned_m, tr.q_wxyz))
        t_img = self.sim.t_s - self.scn.latency_s
        while len(poses) > 1 and poses[1][0] <= t_img + 1e-9:
            poses.popleft()
        _, p, q = poses[0]
        return Observation(tel.t_att, tel.q, tel.rates, tel.vel, self.camera.observe(p, q), tel.pos, tel.acc,
                           self.sim.t_s)

    # --- phases --------------------------------------------------------------------------
    def takeoff(self) -> bool:
        s, scn = self.sim, self.scn
        self.run(0.3)
        # streams nobody here reads, off (what a companion link trims to save bandwidth)
        for mid in (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ODOMETRY, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT):
            self.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, -1)
        # what the product's link asks for: attitude at the control rate, position <= 50 Hz
        rate = scn.control_rate_hz
        for mid, hz in ((mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, rate), (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, min(rate, 50.0))):
            self.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6 / hz)
        if scn.autopilot == "px4":
            self.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4, 3)
            self.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            self.cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.radians(scn.yaw_deg), math.nan, math.nan, math.nan)
        else:
            self.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_SCALED_IMU, 20_000)
            self.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4)
            self.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            self.cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, scn.start_height_m)
        for _ in range(300):
            self.run(0.05)
            if any("takeoff complete" in e for _, e in s.events):
                return True
        return False

    def engage(self, dt: float) -> bool:
        """Stream the law's hold for 1.2 s (PX4 wants the signal first), then OFFBOARD."""
        for _ in range(int(round(1.2 / dt))):
            self.run(dt)
            self.send(self.law.hold(self.observation(), int(self.sim.t_s * 1000)))
        if self.scn.autopilot == "px4":
            self.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6)
        elif self.name == "backstepping":
            self.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 20)   # attitude targets: GUIDED_NOGPS, as the product
        self.run(dt)
        return self.sim.mode_name in OFFBOARD_MODES

    def fly(self) -> dict:
        scn, cfg, sim = self.scn, self.cfg, self.sim
        dt = 1.0 / scn.control_rate_hz
        res = {"index": scn.index, "controller": self.name, "goal": scn.goal, "autopilot": scn.autopilot,
               "success": False, "crashed": False, "final_error_m": None, "settle_s": None,
               "peak_tilt_deg": None, "autopilot_failsafes": 0, "holds_stale": 0, "holds_target": 0,
               "dropouts": 0, "engaged": False}
        if not self.takeoff() or not self.engage(dt):
            res["outcome"] = "not-engaged"
            return res
        res["engaged"] = True
        self.wire.active = True
        self.law.reset(self.observation())
        t0 = sim.t_s
        last_bad, peak, err = 0.0, 0.0, math.inf
        holding, why_prev = False, None
        n_events = len(sim.events)
        while sim.t_s - t0 < self.servo_s - 1e-9:
            now = self.run(dt)
            obs = self.observation()
            why = None
            if obs is None or now - obs.t_s > cfg.safety.telemetry_timeout_s:
                why = "stale"
            elif obs.bearings_frd is None:
                why = "target"
            if why is None and why_prev is not None:
                self.law.reset(obs)          # re-engage after a hold, as at engagement
            msg = self.law.step(obs) if why is None else None
            if msg is None:
                why = why or "target"
                if why != why_prev:
                    res["holds_" + why] += 1
                msg = self.law.hold(obs, int(now * 1000))
            why_prev = why
            self.send(msg)
            tr = sim.truth
            err = math.dist(tr.pos_ned_m, self.goal_ned)
            peak = max(peak, math.degrees(tilt_rad(tr.q_wxyz)))
            if err >= SUCCESS_TOL_M:
                last_bad = now - t0 + dt
            if sim.crashed:
                res["crashed"] = True
                break
        evs = [e for _, e in sim.events[n_events:]]
        res["autopilot_failsafes"] = sum(1 for e in evs if "failsafe" in e or "timeout" in e)
        still = sim.mode_name in OFFBOARD_MODES
        res.update(final_error_m=round(err, 4), peak_tilt_deg=round(peak, 2), dropouts=self.wire.dropouts,
                   mode_at_end=sim.mode_name)
        res["success"] = bool(not res["crashed"] and still and err < SUCCESS_TOL_M)
        res["settle_s"] = round(last_bad, 3) if res["success"] else None
        res["outcome"] = "crashed" if res["crashed"] else ("converged" if res["success"] else
                                                           ("left-offboard" if not still else "not-converged"))
        return res


def fly(scn: Scenario, controller: str, cfg: Config | None = None, servo_s: float = SERVO_S) -> dict:
    """Fly one scenario with one law; the result row (plain JSON types)."""
    return Flight(scn, controller, cfg, servo_s).fly()
