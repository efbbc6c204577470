"""The flavours without a GPS (SimOptions.gps False): the rules their sources give
(docs/no-gps.md). ArduCopter as the real SITL with ../shared/real-sitl/nogps.parm runs
(SIM_GPS1_ENABLE 0, GPS1_TYPE 0, EKF3 on IMU, baro and compass):

- Modes: Mode::requires_GPS() (GUIDED, LOITER, AUTO, RTL, CIRCLE, POSHOLD, BRAKE, SMART_RTL,
  DRIFT, THROW) cannot be entered while armed: Copter::set_mode says "Mode change to GUIDED
  failed: requires position" (a WARNING) and the command FAILS. Disarmed, every mode is
  accepted (`ignore_checks = !armed`): the arming checks decide.
- Arming: before the EKF's yaw alignment every mode fails AP_AHRS::pre_arm_check ("PreArm: AHRS:
  EKF3 still initialising"); afterwards GUIDED_NOGPS, STABILIZE, ALT_HOLD (and the other modes
  that need no position) arm, while a mode that needs one fails AP_Arming::gps_checks: with no
  GPS instance its first failing step is home, which is never set without a position ("PreArm:
  AHRS: waiting for home").
- Boot: "EKF3 IMU0 MAG0 initial yaw alignment complete" when the EKF aligns (sitl.readiness);
  no origin is ever set, so no GPS_GLOBAL_ORIGIN.
- Telemetry (sitl.messages): no LOCAL_POSITION_NED, GLOBAL_POSITION_INT, HOME_POSITION or
  GPS_GLOBAL_ORIGIN; GPS_RAW_INT fix_type 0; SYS_STATUS without the GPS sensor; EKF_STATUS_REPORT
  with attitude, vertical velocity and height, in constant-position mode; the height in AHRS2
  and VFR_HUD.climb.
- LAND needs no position (it descends without holding its horizontal position); RTL needs one.

PX4 1.18 without GNSS: below (PX4_*), used by sitl.px4.
"""

from __future__ import annotations

from typing import Any

from sitl.protocol import SEV_INFO

ALIGNED_TEXT = "EKF3 IMU0 MAG0 initial yaw alignment complete"
NOT_ALIGNED_TEXT = "PreArm: AHRS: EKF3 still initialising"
NO_HOME_TEXT = "PreArm: AHRS: waiting for home"


def mode_refusal(ap: Any, mode: str) -> str | None:
    """The STATUSTEXT with which a mode change is refused without a position (None: allowed)."""
    if ap.armed and mode in ap.NEEDS_POSITION:
        return f"Mode change to {mode} failed: requires position"
    return None


def prearm_failure(ap: Any) -> str | None:
    """The first failing pre-arm check for arming in the current mode (None: all pass)."""
    if not ap.ready.prearm(ap.t_s):
        return NOT_ALIGNED_TEXT
    if ap.mode in ap.NEEDS_POSITION:
        return NO_HOME_TEXT
    return None


class NoGpsBoot:
    """The boot texts of the EKF without a GPS: its yaw alignment, once."""

    def __init__(self) -> None:
        self.aligned = False

    def update(self, ap: Any) -> None:
        if not self.aligned and ap.ready.prearm(ap.t_s):
            self.aligned = True
            ap.statustext(SEV_INFO, ALIGNED_TEXT)
            ap.event("EKF aligned (no GPS)")


# --- PX4 1.18 (src/modules/commander: ModeUtil/mode_requirements.cpp, Commander.cpp) ----------
# OFFBOARD needs only rates, attitude and the offboard signal (and, per offboardCheck.cpp, a
# local position for position setpoints, a velocity for velocity ones: body rates need neither).
# These need a (local or global) position, which EKF2 without GPS does not have:
PX4_NEEDS_POSITION = {"AUTO.LOITER": "Hold", "AUTO.TAKEOFF": "Takeoff", "AUTO.MISSION": "Mission",
                      "AUTO.RTL": "Return", "POSCTL": "Position"}
PX4_NOT_ALIGNED_TEXT = "Preflight Fail: no heading reference"
# Land needs a position too (mode_req_local_position_relaxed), but the real 1.18 SIH without GNSS
# ACCEPTED a DO_SET_MODE AUTO.LAND in flight, said "Failsafe activated" and descended (Descend,
# shown as AUTO.LAND), landed and disarmed (tests/data/real-sitl/px4-nogps.tlog.xz); the
# flavour's offboard loss ends the same way
PX4_DESCEND_TEXT = "Failsafe activated"


def px4_mode_refusal(ap: Any, mode: str) -> str | None:
    """Commander::printRejectMode's text for a mode that cannot run without a position."""
    name = PX4_NEEDS_POSITION.get(mode)
    return None if name is None else f"Switching to {name} is currently not available"


def px4_arm_refusal(ap: Any) -> str | None:
    """Why PX4 without a GPS refuses to arm in its current mode (None: it arms)."""
    if not ap.ready.prearm(ap.t_s):
        return PX4_NOT_ALIGNED_TEXT
    if ap.mode in PX4_NEEDS_POSITION:
        return "Arming denied: Resolve system health failures first"
    return None
