"""The landing: servo settled -> descend along the profile -> touch down -> thrust cut -> disarm
(a phase group of `Mission`, like startup.py and leave.py; `MissionParams.land` turns it on).

    servo --(settled on its own estimate)--> land: descend -> ground -> disarm -> done:landed
                                                   descend -> handover (touchdown = autopilot)

- Settled: the servo's own estimate of the camera position relative to the target (the vision
  filter's position, else the bearings' fix) stays within land.settle_tol_m of the desired one
  for land.settle_s. This is the product's rule, on its estimate; the judge's truth is not used.
- Descend: the desired height follows the profile (descent.py), the goal centroid and the
  feature scaling A(h) with it (Controller.set_reference), the centroid error regulated by the
  same law. Below the last usable view (a sample without bearings, under land.lost_height_m)
  the law flies on bearings computed from the estimated position: the vision filter's,
  propagated on the IMU, else the autopilot's position plus the offset the last bearings
  gave (their correction). The view limit is off then: there is no camera view to keep.
- Ground (touchdown = own): the product's land detector (touchdown.py, PX4's rule) sees
  ground contact on the thrust the law asks for and |vz|; the thrust is then cut to
  limits.thrust_min_norm over CUT_S, level; landed when the detector says so or the autopilot's
  EXTENDED_SYS_STATE says on ground. Disarm: MAV_CMD_COMPONENT_ARM_DISARM 0, never forced.
- Handover (touchdown = autopilot): below land.handover_height_m the autopilot's LAND takes
  the last centimetres; we stop streaming once it flies, and wait for its own disarm.
- Failsafes: the target lost above lost_height_m is the servo's (level hold, hand back:
  hold:target-lost); below it lost_action: continue (default: descend on the estimate) or climb
  (back up on the estimate to the start height; the descent resumes when the target is seen
  acquire_samples times in a row, the hand-back follows if it is not). Near the view's floor
  (the height where the camera's cone no longer holds every point) the loss is the view
  ending: the descent goes on either way. Link lost: stop sending,
  the autopilot's failsafe (as in the servo). A pilot's mode change: stop sending.
"""

from __future__ import annotations

import dataclasses
import math

from offboard.control.relative import position_fix
from offboard.frames import quat_to_rot
from offboard.runtime.descent import FeatureScaling, Profile, ProfileParams
from offboard.runtime.state import REPEAT_MAX_S, State, Tick
from offboard.runtime.touchdown import LandDetector
from offboard.safety.envelope import level_hold_command
from offboard.types import Observation, Vec3

BIAS_TAU_S = 1.0            # the autopilot velocity's error, as the vision filter sees it, low-passed over this
VIEW_FLOOR_MARGIN = 1.2      # a loss this close above the view's floor is the view ending, not a fault
CUT_S = 0.3                 # thrust ramp from the law's to the minimum after ground contact
HANDOVER_TIMEOUT_S = 30.0   # the autopilot's LAND has this long to land and disarm


def profile_params(cfg) -> ProfileParams:
    """The descent profile of a Config: from the servo's desired height."""
    ld = cfg.land
    return ProfileParams(-cfg.desired.position_m[2], ld.descent_gain_1_s, ld.min_speed_m_s, ld.max_speed_m_s,
                         ld.ramp_s, ld.end_height_m, ld.rest_height_m)


@dataclasses.dataclass
class LandingRun:
    """What the landing has done so far (read by report.py for the summary)."""

    sub: str = "settle"
    settled_since_s: float | None = None
    touchdown_t_s: float | None = None      # vehicle time the touchdown was detected
    touchdown_by: str = ""                  # "detector" | "autopilot landed state" | "autopilot LAND"
    disarmed: bool = False
    blind_s: float | None = None            # vehicle time the law first flew on the estimate
    climbs: int = 0
    height_m: float | None = None           # the profile's desired height now
    offset_ned_m: Vec3 | None = None        # bearings' fix minus the autopilot's position
    vz_bias_m_s: float = 0.0                # vision filter's vertical velocity minus the autopilot's
    blind_pos_ned_m: Vec3 | None = None     # the dead-reckoned position below the view
    blind_t_s: float = 0.0
    last_t_s: float | None = None
    since_s: float = 0.0                    # host time the sub-phase began
    cut_from: float = 0.0
    seen: int = 0


class LandingPhases:
    """_settled_for_landing (asked by the servo), _begin_landing and the land phase."""

    landing: LandingRun | None = None

    # ------------------------------------------------------------------ estimate
    def _relative_position(self, o: Observation) -> Vec3 | None:
        """The camera's estimated NED position about the target centre (m), or None.

        With the target in view: the vision filter's position (else the bearings' fix); the
        offset from the autopilot's position to it, and the autopilot's vertical velocity error as the
        filter sees it (low-passed over BIAS_TAU_S), are learnt. Without: the filter's position
        when the view was lost, carried on horizontally by the filter's own velocity (its last
        fix carried on by the IMU) and vertically by the autopilot's velocity corrected by that
        error (the last bearings' correction). Horizontally because the autopilot's velocity
        error (PX4's) changes within the seconds below the view, so a learnt correction goes
        stale; vertically because the filter misses the touchdown's stop (a spike between two
        IMU samples), which the autopilot's velocity shows. Without the filter: the autopilot's
        position plus the learnt offset."""
        L = self.landing
        ap = o.pos_ned_m if o.pos_ned_m is not None and all(map(math.isfinite, o.pos_ned_m)) else None
        rel = self.controller.relative if self.controller is not None else None
        pred = None
        if rel is not None and rel.x is not None:
            # predicted as the filter will (bearings made from its last state would pull it
            # back to where it was, and its velocity down with it)
            dt = o.t_s - rel.t_s if rel.t_s is not None and o.t_s > rel.t_s else 0.0
            a = rel.acc_ned
            pred = tuple(rel.x[i][0] + rel.x[i][1] * dt + 0.5 * a[i] * dt * dt for i in range(3))
            vap = o.vel_ned_m_s
            if all(map(math.isfinite, vap)):
                if o.bearings_frd is not None:   # the autopilot's velocity error, as the filter sees it
                    k = min(1.0, dt / BIAS_TAU_S)
                    L.vz_bias_m_s += k * (rel.x[2][1] - vap[2] - L.vz_bias_m_s)
                    L.blind_pos_ned_m = None
                else:
                    # dead reckoning from where the filter was when the view was lost, on its own
                    # track: pinned to the filter's drifting position it would drift with it
                    dr_dt = o.t_s - L.blind_t_s if L.blind_pos_ned_m is not None else dt
                    start = L.blind_pos_ned_m if L.blind_pos_ned_m is not None else (rel.x[0][0], rel.x[1][0], rel.x[2][0])
                    vf = rel.velocity(vap)   # the filter's own velocity: its last fix carried on by the IMU
                    v_dr = (vf[0], vf[1], vap[2] + L.vz_bias_m_s)
                    pred = tuple(start[i] + v_dr[i] * dr_dt for i in range(3))
                    L.blind_pos_ned_m, L.blind_t_s = pred, o.t_s
        if o.bearings_frd is not None:
            x = pred if pred is not None else position_fix(quat_to_rot(o.q_wxyz), o.bearings_frd, self.cfg.target.points_m)
            if x is not None and ap is not None:
                L.offset_ned_m = tuple(xi - pi for xi, pi in zip(x, ap))
            return x
        if pred is None and L.offset_ned_m is not None and ap is not None:
            return tuple(pi + d for pi, d in zip(ap, L.offset_ned_m))
        return pred

    def _settled_for_landing(self, now_s: float) -> bool:
        """The servo's settle rule on its own estimate (module docstring)."""
        o, L = self.last_obs, self.landing
        if o is None or self.last_obs_s != now_s or o.bearings_frd is None:
            return False
        x = self._relative_position(o)
        goal = self.cfg.desired.position_m
        if x is None or math.dist(x, goal) >= self.cfg.land.settle_tol_m:
            L.settled_since_s = None
            return False
        if L.settled_since_s is None:
            L.settled_since_s = now_s
        return now_s - L.settled_since_s >= self.cfg.land.settle_s

    # ------------------------------------------------------------------ the phase
    def _begin_landing(self, now_s: float) -> Tick:
        cfg, L = self.cfg, self.landing
        g = cfg.gains
        base = (1.0, 1.0, g.depth_gain) if g.feature == "conditioned" else (1.0, 1.0, 1.0)
        self._profile = Profile(profile_params(cfg))
        self._scaling = FeatureScaling(cfg.target.points_m, cfg.weights, cfg.desired.position_m, base)
        self._view_floor_m = self._scaling.view_floor_m(cfg.camera.fov_deg)
        self._detector = LandDetector(cfg.limits.thrust_min_norm, cfg.land.contact_vz_m_s, cfg.land.trigger_s)
        L.height_m = self._profile.height_m
        L.last_t_s = self.last_obs.t_s if self.last_obs is not None else None
        self._land_sub(now_s, "descend")
        self._go(now_s, State.LAND, f"servo settled within {cfg.land.settle_tol_m:g} m for {cfg.land.settle_s:g} s "
                                    "(its own estimate): descending")
        return self._land(now_s)

    def _land_sub(self, now_s: float, sub: str) -> None:
        self.landing.sub, self.landing.since_s = sub, now_s

    def _land(self, now_s: float) -> Tick:
        L, link = self.landing, self.link
        verdict = self.watchdog.check(now_s)
        if L.sub == "handover" and link.mode_is("land"):
            return self._handed_over(now_s, verdict)
        if not link.armed and L.sub != "disarm" and link.landed is not False:
            # the autopilot's own land detector disarmed it first (PX4 COM_DISARM_LAND)
            L.disarmed, L.touchdown_by = True, L.touchdown_by or "autopilot auto-disarm"
            o = self.last_obs
            L.touchdown_t_s = L.touchdown_t_s or (o.t_s if o is not None else None)
            self._streaming = False
            self._finish(now_s, "done:landed", f"landed; the autopilot disarmed ({L.touchdown_by})")
            return Tick()
        if verdict.problem == "link-lost" or L.sub in ("descend", "handover"):
            ended = self._lost_or_taken(now_s, verdict, " while landing")
            if ended is not None:
                return ended
        if L.sub in ("ground", "disarm"):
            return self._on_ground(now_s)
        o = self.last_obs
        fresh = o is not None and self.last_obs_s == now_s
        low = L.height_m is not None and L.height_m < self.cfg.land.lost_height_m
        problem = verdict.problem
        if problem == "target-lost" and low:
            problem = None           # below the lost height: the estimate flies (lost_action)
        if problem is not None:
            self._failsafe(now_s, problem, f"level hold, then {self.p.handback}", verdict.message + " while landing")
            self._handback_reason, self._handback_kind = verdict.message, problem
            self._go(now_s, State.HANDBACK, problem)
            return self._handback(now_s)
        if not fresh or self.controller is None:
            if self.last_cmd is not None and now_s - self._servo_cmd_s <= REPEAT_MAX_S:
                return Tick(self._send(now_s, self.last_cmd, o))
            # level on the law's hover estimate: the hover stream's height hold would climb
            # back to the height the stream began at
            hover = self.controller.estimator.hover_norm if self.controller is not None else self.hover_norm
            return Tick(self._send(now_s, level_hold_command(o, hover, self.cfg.limits), o))
        return self._descend(now_s, o, low)

    def _descend(self, now_s: float, o: Observation, low: bool) -> Tick:
        L, ld, prof = self.landing, self.cfg.land, self._profile
        seen = o.bearings_frd is not None
        L.seen = L.seen + 1 if seen else 0
        if not seen and not low:
            # above the lost height a sample without the target: level, until it is back or
            # the watchdog's target timeout hands back (the servo's rule)
            hold = level_hold_command(o, self.controller.estimator.hover_norm, self.cfg.limits)
            self._servo_cmd_s = now_s
            return Tick(self._send(now_s, hold, o))
        expected = L.height_m is not None and L.height_m < VIEW_FLOOR_MARGIN * self._view_floor_m
        if not seen and ld.lost_action == "climb" and prof.direction > 0 and not expected:
            L.climbs += 1
            prof.restart_ramp(-1)
            self._failsafe(now_s, "target-lost", "climb on the estimate to re-acquire",
                           f"target lost at {L.height_m:.2f} m (below land.lost_height_m)")
        elif seen and prof.direction < 0 and L.seen >= self.p.acquire_samples:
            prof.restart_ramp(1)
        if prof.direction < 0 and prof.height_m >= prof.p.start_height_m and not seen:
            msg = f"target not re-acquired by the climb back to {prof.p.start_height_m:g} m"
            self._failsafe(now_s, "target-lost", f"level hold, then {self.p.handback}", msg)
            self._handback_reason, self._handback_kind = msg, "target-lost"
            self._go(now_s, State.HANDBACK, "target-lost")
            return self._handback(now_s)
        dt = o.t_s - L.last_t_s if L.last_t_s is not None else 0.0
        L.last_t_s = o.t_s
        h = prof.advance(dt)
        L.height_m = h
        x = self._relative_position(o)
        if not seen:
            synth = self._bearings_from(o, x)
            if synth is None:   # no estimate to fly on: level, the watchdog decides
                return Tick(self._send(now_s, level_hold_command(o, self.controller.estimator.hover_norm,
                                                                 self.cfg.limits), o))
            if L.blind_s is None:
                L.blind_s = o.t_s
            o = dataclasses.replace(o, bearings_frd=synth)
        sc = self._scaling
        self.controller.set_reference(sc.goal_centroid(h), sc.cond(h), (0.0, 0.0, prof.speed_m_s()), view_limit=seen)
        cmd, status = self.controller.step(o)
        status.extra["land_height_m"] = h
        status.extra["land_blind"] = not seen
        self._servo_cmd_s = now_s
        tick = Tick(self._send(now_s, cmd, o), status)
        if L.sub == "handover":
            self._request(now_s, lambda: self.link.set_mode("land", now_s))
            return tick
        if ld.touchdown == "autopilot" and x is not None and -x[2] - ld.rest_height_m <= ld.handover_height_m:
            self._land_sub(now_s, "handover")
            self._say(f"handing over to the autopilot's LAND at {-x[2]:.2f} m")
            return tick
        if self._detect(o, cmd.thrust_norm) >= 1:
            self._land_sub(now_s, "ground")
            L.cut_from = cmd.thrust_norm
            if self.controller is not None:
                self.controller.state.engaged = False
        return tick

    def _detect(self, o: Observation, thrust_norm: float) -> int:
        """The land detector on the thrust sent, the autopilot's vz (it sees the ground; the
        vision filter on the IMU alone does not) and the body rates."""
        vz = o.vel_ned_m_s[2]
        if not math.isfinite(vz) and self.controller is not None and self.controller.relative is not None:
            vz = self.controller.relative.velocity((math.nan,) * 3)[2]
        # the autopilot's hover parameter, as PX4's detector takes MPC_THR_HOVER: the law's own
        # estimate learns the ground's reaction once the vehicle rests on it
        return self._detector.update(o.t_s, thrust_norm, self.hover_norm, vz, math.hypot(o.rate_frd_rad_s[0], o.rate_frd_rad_s[1]))

    def _on_ground(self, now_s: float) -> Tick:
        """Thrust cut to the minimum, level; landed by our detector or the autopilot's landed
        state; then the disarm request until the autopilot is disarmed (or disarm_timeout_s)."""
        L, link, lim = self.landing, self.link, self.cfg.limits
        o = self.last_obs
        fresh = o is not None and self.last_obs_s == now_s
        r = min(1.0, (now_s - L.since_s) / CUT_S) if L.sub == "ground" else 1.0
        th = L.cut_from + (lim.thrust_min_norm - L.cut_from) * r
        cmd = level_hold_command(o, th, lim)
        if L.sub == "ground":
            stage = self._detect(o, cmd.thrust_norm) if fresh else self._detector.stage
            if stage == 0:
                # not on the ground after all (it sank or moved as the thrust fell): the law
                # flies the profile again, from a fresh engagement
                self._land_sub(now_s, "descend")
                return Tick(self._send(now_s, level_hold_command(o, self.controller.estimator.hover_norm, lim), o))
            if stage >= 3 or (stage >= 1 and r >= 1.0 and link.landed is True):
                L.touchdown_t_s = o.t_s if o is not None else None
                L.touchdown_by = "detector" if stage >= 3 else "autopilot landed state"
                self._land_sub(now_s, "disarm")
                self._say(f"touchdown ({L.touchdown_by}): disarming")
        if L.sub == "disarm":
            if not link.armed:
                L.disarmed = True
                self._streaming = False
                self._finish(now_s, "done:landed", f"landed ({L.touchdown_by}) and disarmed")
                return Tick()
            if now_s - L.since_s > self.cfg.land.disarm_timeout_s:
                self._finish(now_s, "done:landed", f"landed ({L.touchdown_by}); the autopilot did not disarm "
                                                   f"within {self.cfg.land.disarm_timeout_s:g} s")
                return Tick()
            self._request(now_s, lambda: link.arm(False, now_s))
        return Tick(self._send(now_s, cmd, o))

    def _handed_over(self, now_s: float, verdict) -> Tick:
        """The autopilot's LAND flies: nothing of ours is sent; done once it has disarmed."""
        L, link = self.landing, self.link
        self._streaming = False
        if L.touchdown_by == "":
            L.touchdown_by = "autopilot LAND"
            L.since_s = now_s
        if not link.armed:
            L.disarmed = True
            o = self.last_obs
            L.touchdown_t_s = o.t_s if o is not None else None
            self._finish(now_s, "done:landed", "the autopilot's LAND landed and disarmed")
        elif verdict.problem == "link-lost" or now_s - L.since_s > HANDOVER_TIMEOUT_S:
            self._finish(now_s, "done:landed" if link.landed else "aborted:land-timeout",
                         f"the autopilot's LAND did not disarm within {HANDOVER_TIMEOUT_S:g} s")
        return Tick()

    # ------------------------------------------------------------------ blind
    def _bearings_from(self, o: Observation, x: Vec3 | None) -> tuple[Vec3, ...] | None:
        """The bearings (FRD) the target points would have from the estimated position x."""
        if x is None:
            return None
        R = quat_to_rot(o.q_wxyz)
        out = []
        for P in self.cfg.target.points_m:
            d0, d1, d2 = P[0] - x[0], P[1] - x[1], P[2] - x[2]
            b = (R[0] * d0 + R[3] * d1 + R[6] * d2, R[1] * d0 + R[4] * d1 + R[7] * d2, R[2] * d0 + R[5] * d1 + R[8] * d2)
            n = math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
            if not (n > 1e-6 and math.isfinite(n)):
                return None
            out.append((b[0] / n, b[1] / n, b[2] / n))
        return tuple(out)
