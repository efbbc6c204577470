"""A small scripted vehicle behind the VehicleLink calls the runtime makes, with the
attributes the link contract promises (dialect, rc_present, truth): for unit tests of the
mission and the runner without the SITL.

It hovers where it is (or climbs to a takeoff height at climb_m_s), switches modes when
asked (after `mode_delay_s`, refusing those in `refuse`), and answers requests at once.
Its estimate can drift from its truth (`estimate_drift_m_s`, north)."""

from __future__ import annotations

from dataclasses import dataclass, field

from offboard.dialect import by_name
from offboard.link.base import LinkStats, Pending, VehicleInfo
from offboard.types import Observation, TruthSample


@dataclass
class FakeLink:
    autopilot: str = "ardupilot"
    rate_hz: float = 50.0
    pos_ned_m: tuple = (0.0, 0.0, -3.0)
    armed: bool = True
    mode_name: str | None = "GUIDED"
    rc_present: bool = False
    hover_thrust_norm: float | None = 0.4
    heartbeat: bool = True
    estimate_after_s: float = 0.0        # no position estimate before this (EKF not ready)
    prearm_ok_after_s: float = 0.0
    estimate_drift_m_s: float = 0.0
    descend_in: frozenset = frozenset({"LOITER"})   # modes that sink with no RC (ArduPilot LOITER)
    sink_m_s: float = 0.5
    refuse: frozenset = frozenset()
    send_truth: bool = True
    samples_until_s: float = float("inf")   # telemetry stops then (the heartbeat goes on)
    expose_prearm: bool = False             # link.prearm_ok as SYS_STATUS's pre-arm bit says (else None)
    prearm_ok: bool | None = None
    stats: LinkStats = field(default_factory=LinkStats)
    requested_modes: list = field(default_factory=list)
    info: VehicleInfo | None = None
    truth: TruthSample | None = None
    last_rx_s: float | None = None
    statustext: list = field(default_factory=list)   # (host time, severity, text), like the links

    def __post_init__(self):
        self.dialect = by_name(self.autopilot)
        # RC as ArduCopter's SITL reports it: its own input (throttle at the bottom) or, with
        # rc_present, a pilot's sticks centred; and the parameters that read the throttle
        thr = 1500 if self.rc_present else 1000
        self.rc_input = (8, 255, (1500, 1500, thr, 1500, 1800, 1000, 1000, 1800) + (0,) * 10)
        self.params = {"RCMAP_THROTTLE": 3.0, "THR_DZ": 100.0, "RC3_MIN": 1000.0, "RC3_MAX": 2000.0,
                       "RC3_TRIM": 1500.0, "RC3_DZ": 30.0}
        self._t0 = None
        self._last_sample = -1e9
        self._vel_d = 0.0

    # -- what the runtime reads ---------------------------------------------------------
    def _now(self) -> float:
        return 0.0 if self._t0 is None else self._clock - self._t0

    def mode_is(self, generic: str) -> bool:
        return self.dialect.mode_is(generic, self.mode_name)

    def poll(self, now_s: float) -> list[Observation]:
        if self._t0 is None:
            self._t0, self._clock = now_s, now_s
        dt = now_s - self._clock
        self._clock = now_s
        if not self.heartbeat:
            return []
        self.last_rx_s = now_s
        if self._now() < self.prearm_ok_after_s and (not self.statustext or now_s - self.statustext[-1][0] > 5.0):
            self.statustext.append((now_s, 2, "PreArm: EKF attitude is bad"))  # repeated while failing
        if self.expose_prearm:
            self.prearm_ok = self._now() >= self.prearm_ok_after_s
        if self.info is None:
            self.info = VehicleInfo(self.autopilot, 1, 1, 2)
        n, e, d = self.pos_ned_m
        self._vel_d = self.sink_m_s if self.mode_name in self.descend_in and not self.rc_present and d < 0 else 0.0
        self.pos_ned_m = (n, e, min(0.0, d + self._vel_d * dt))
        t = self._now()
        if self.send_truth:
            self.truth = TruthSample(t, now_s, self.pos_ned_m, (0.0, 0.0, self._vel_d), (1.0, 0.0, 0.0, 0.0))
        if now_s - self._last_sample < 1.0 / self.rate_hz or t > self.samples_until_s:
            return []
        self._last_sample = now_s
        self.stats.samples += 1
        est = None
        if t >= self.estimate_after_s:
            est = (self.pos_ned_m[0] + self.estimate_drift_m_s * t, self.pos_ned_m[1], self.pos_ned_m[2])
        return [Observation(t, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, self._vel_d), None, est,
                            None, now_s)]

    def service(self, now_s: float) -> None:
        pass

    def send_setpoint(self, cmd, now_s: float) -> bool:
        self.stats.setpoints_sent += 1
        return True

    def _done(self, what: str, now_s: float, ok: bool = True) -> Pending:
        return Pending(what, now_s, result=0 if ok else 4)

    def set_mode(self, generic: str, now_s: float) -> Pending:
        self.requested_modes.append(generic)
        if generic in self.refuse:
            return self._done(f"mode {generic}", now_s, False)
        names = sorted(self.dialect.mode_names[generic])
        self.mode_name = names[0]
        return self._done(f"mode {generic}", now_s)

    def arm(self, arm: bool, now_s: float) -> Pending:
        self.armed = arm
        return self._done("arm", now_s)

    def takeoff(self, alt_m: float, now_s: float) -> Pending:
        n, e, _ = self.pos_ned_m
        self.pos_ned_m = (n, e, -alt_m)
        return self._done("takeoff", now_s)

    def request_telemetry(self, rate_hz: float, now_s: float) -> None:
        pass

    def request_param(self, name: str, now_s: float) -> None:
        pass

    def prepare_offboard(self, now_s: float) -> Pending:
        return self._done("prepare", now_s)

    def restore_params(self, now_s: float) -> list[str]:
        return []
