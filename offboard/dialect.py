"""What each autopilot means on the wire: one table per autopilot, used by every link, the
runtime and the CLI (the SITL keeps its own, independent description: it is the check).

Pure data and small pure functions: no pymavlink, no I/O. Mode encodings, MAV_CMD numbers and
parameter names are MAVLink's / the autopilots' own (see AUTOPILOTS.md in the shared notes,
PX4's `px4_custom_mode.h` and ArduCopter's `mode.h`).

Generic mode names (what the runtime asks for):
  offboard     external body-rate + thrust setpoints are flown (PX4 OFFBOARD, ArduPilot GUIDED_NOGPS)
  guided       external position / velocity targets (SET_POSITION_TARGET_LOCAL_NED) are flown
               (PX4 OFFBOARD; ArduPilot GUIDED: GUIDED_NOGPS takes attitude targets only). The
               baselines' servo mode; on ArduPilot the same mode as hold and takeoff
  hold         holds position with no pilot input (PX4 AUTO.LOITER, ArduPilot GUIDED, which
               holds its last position target when setpoints stop)
  brake        stop now and hold (ArduPilot BRAKE; PX4 has none: AUTO.LOITER)
  loiter       the pilot-stick position hold (PX4 AUTO.LOITER; ArduPilot LOITER, which descends
               with no RC because its climb rate is the throttle stick)
  takeoff      the mode the autopilot's own takeoff is commanded from (PX4 AUTO.LOITER, ArduPilot GUIDED)
  land, rtl    land here / return to launch
  pilot        the manual mode a pilot takes over in (PX4 POSCTL, ArduPilot ALT_HOLD)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

# MAV_AUTOPILOT
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12

# MAV_CMD
CMD_NAV_TAKEOFF = 22
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
CMD_SET_MESSAGE_INTERVAL = 511
CMD_REQUEST_MESSAGE = 512

# message ids the links ask for by number (MAVLink common)
MSG_HEARTBEAT = 0
MSG_GPS_GLOBAL_ORIGIN = 49
MSG_RC_CHANNELS = 65

# MAV_PARAM_TYPE
PARAM_TYPE_INT32 = 6
PARAM_TYPE_REAL32 = 9

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

# PX4 custom_mode = (sub << 24) | (main << 16)
PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD",
            7: "STABILIZED", 8: "RATTITUDE"}
PX4_AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND",
                8: "FOLLOW_TARGET", 9: "PRECLAND"}

AP_COPTER_MODES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
                   6: "RTL", 7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP",
                   15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB",
                   20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
                   25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL"}

GUID_OPTIONS_THRUST_BIT = 8  # ArduPilot GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is throttle


def px4_mode_name(custom_mode: int) -> str:
    """PX4 custom_mode -> 'OFFBOARD', 'AUTO.LOITER', ..."""
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    name = PX4_MAIN.get(main, f"MAIN{main}")
    if main == 4:
        name += "." + PX4_AUTO_SUB.get(sub, f"SUB{sub}")
    return name


def ap_mode_name(custom_mode: int) -> str:
    """ArduCopter custom_mode -> 'GUIDED_NOGPS', 'LOITER', ..."""
    return AP_COPTER_MODES.get(custom_mode, f"MODE{custom_mode}")


@dataclass(frozen=True)
class ParamCheck:
    """What prepare_offboard needs of one parameter: is_ok(value) and the value to set."""

    name: str
    is_ok: Callable[[float], bool]
    fixed: Callable[[float], float]


@dataclass(frozen=True)
class Dialect:
    """One autopilot's wire conventions.

    modes: generic name -> DO_SET_MODE params (p1, p2[, p3]) after the CUSTOM_MODE flag.
    mode_names: generic name -> the vehicle-side names that count as being in it.
    takeoff_alt_param: set before NAV_TAKEOFF (PX4 reads the height from MIS_TAKEOFF_ALT when
      the command's altitude is NaN); None: NAV_TAKEOFF p7 carries the relative height.
    interval_p3_must_be_zero: ArduPilot DENIES SET_MESSAGE_INTERVAL with p3 != 0.
    int_params: parameters stored as INT32 when the autopilot has not reported a type yet.
    param_bytewise: integer parameters travel bytewise in PARAM_SET/PARAM_VALUE's float (PX4,
      MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); False: cast to float (ArduPilot, C_CAST).
    handback: generic modes to hand back to, in order (each tried once the one before is seen);
      handback_with_rc is used when a pilot has the sticks (offboard.runtime.hold decides).
    holds_alone: the generic modes that hold position with no pilot on the sticks (the modes a
      user may choose to hand back to); hold_escalation: the holding modes in the order the
      runtime falls back through when a hold fails (from the one the pilot flies to the one
      that needs nothing of anyone).
    pilot_throttle: a pilot-stick hold mode takes its climb rate from the throttle stick
      (ArduPilot: RCMAP_THROTTLE, RCn_MIN/MAX/DZ, THR_DZ); False: its hold needs no sticks.
    truth_msg: the simulator's ground-truth message id a SITL of this autopilot streams on
      request (HIL_STATE_QUATERNION 115 for PX4, SIM_STATE 108 for ArduPilot).
    imu_msg: the message carrying specific force (HIGHRES_IMU 105 on PX4; RAW_IMU 27, scaled
      in mG, is what ArduPilot offers on request, with SCALED_IMU 26 as the same in mG).
    """

    name: str
    label: str
    mav_autopilot: int
    modes: dict[str, tuple[float, ...]]
    mode_names: dict[str, frozenset[str]]
    mode_name: Callable[[int], str]
    hover_param: str
    offboard_loss_param: str
    takeoff_alt_param: str | None
    interval_p3_must_be_zero: bool
    int_params: frozenset[str]
    param_bytewise: bool
    handback: tuple[str, ...]
    handback_with_rc: tuple[str, ...]
    holds_alone: frozenset[str]
    hold_escalation: tuple[str, ...]
    pilot_throttle: bool
    pilot_mode: str
    truth_msg: int
    imu_msg: int

    def mode_is(self, generic: str, vehicle_mode_name: str | None) -> bool:
        return vehicle_mode_name is not None and vehicle_mode_name in self.mode_names.get(generic, frozenset())

    def set_mode_params(self, generic: str) -> tuple[float, ...]:
        """DO_SET_MODE params p1..: (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main[, sub])."""
        return (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),) + tuple(float(x) for x in self.modes[generic])

    def custom_mode(self, generic: str) -> int:
        """HEARTBEAT.custom_mode of the generic mode: PX4 (sub << 24) | (main << 16) from its
        (main, sub) pair, ArduPilot its mode number."""
        m = self.modes[generic]
        return (int(m[1]) << 24) | (int(m[0]) << 16) if len(m) == 2 else int(m[0])

    def param_type(self, name: str) -> int:
        """The MAV_PARAM_TYPE this autopilot stores `name` as (when it has not told us yet)."""
        return PARAM_TYPE_INT32 if name in self.int_params else PARAM_TYPE_REAL32

    def handback_modes(self, pilot_on_sticks: bool) -> tuple[str, ...]:
        return self.handback_with_rc if pilot_on_sticks else self.handback

    def next_hold(self, generic: str) -> str:
        """The holding mode to fall back to when `generic` failed to hold: the next one in
        hold_escalation, LAND after the last (or for a mode not in the list)."""
        seq = self.hold_escalation
        for i, m in enumerate(seq[:-1]):
            if m == generic or self.mode_names.get(m) == self.mode_names.get(generic):
                return seq[i + 1]
        return "land"

    def offboard_param_checks(self, loss_timeout_s: float) -> tuple[ParamCheck, ...]:
        """The offboard-loss timeout at most loss_timeout_s (until it expires the autopilot keeps
        flying our last body rates); ArduPilot also GUID_OPTIONS bit 3 (thrust is throttle)."""
        lim = loss_timeout_s
        checks = [ParamCheck(self.offboard_loss_param, lambda v: 0.0 < v <= lim + 1e-6, lambda v: lim)]  # NaN: not ok
        if self.name == "ardupilot":
            # a non-finite value read off the wire is "not ok" and is replaced, never int()-ed
            checks.insert(0, ParamCheck("GUID_OPTIONS",
                                        lambda v: math.isfinite(v) and bool(int(v) & GUID_OPTIONS_THRUST_BIT),
                                        lambda v: float((int(v) if math.isfinite(v) else 0) | GUID_OPTIONS_THRUST_BIT)))
        return tuple(checks)

    def hover_ok(self, value: float | None) -> float | None:
        """The hover parameter's value if it is usable (finite, 0.05..0.95), else None."""
        return value if value is not None and math.isfinite(value) and 0.05 <= value <= 0.95 else None


PX4 = Dialect(
    name="px4", label="PX4", mav_autopilot=MAV_AUTOPILOT_PX4,
    modes={"offboard": (6, 0), "guided": (6, 0), "hold": (4, 3), "brake": (4, 3), "loiter": (4, 3), "takeoff": (4, 3),
           "land": (4, 6), "rtl": (4, 5), "pilot": (3, 0)},
    mode_names={"offboard": frozenset({"OFFBOARD"}), "guided": frozenset({"OFFBOARD"}),
                "hold": frozenset({"AUTO.LOITER"}),
                "brake": frozenset({"AUTO.LOITER"}), "loiter": frozenset({"AUTO.LOITER"}),
                "takeoff": frozenset({"AUTO.LOITER", "AUTO.TAKEOFF"}), "land": frozenset({"AUTO.LAND"}),
                "rtl": frozenset({"AUTO.RTL"}), "pilot": frozenset({"POSCTL"})},
    mode_name=px4_mode_name, hover_param="MPC_THR_HOVER", offboard_loss_param="COM_OF_LOSS_T",
    takeoff_alt_param="MIS_TAKEOFF_ALT", interval_p3_must_be_zero=False,
    int_params=frozenset({"COM_OBL_RC_ACT", "COM_RC_IN_MODE", "NAV_DLL_ACT", "COM_ARM_WO_GPS",
                          "MAV_SYS_ID", "MAV_COMP_ID", "COM_RCL_EXCEPT"}),
    param_bytewise=True,
    handback=("hold",), handback_with_rc=("hold",),
    holds_alone=frozenset({"hold", "brake", "loiter"}), hold_escalation=("hold",), pilot_throttle=False,
    pilot_mode="pilot",
    truth_msg=115, imu_msg=105,
)

ARDUPILOT = Dialect(
    name="ardupilot", label="ArduPilot", mav_autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes={"offboard": (20,), "guided": (4,), "hold": (4,), "brake": (17,), "loiter": (5,), "takeoff": (4,),
           "land": (9,), "rtl": (6,), "pilot": (2,)},
    mode_names={"offboard": frozenset({"GUIDED_NOGPS"}), "guided": frozenset({"GUIDED"}),
                "hold": frozenset({"GUIDED"}),
                "brake": frozenset({"BRAKE"}), "loiter": frozenset({"LOITER"}),
                "takeoff": frozenset({"GUIDED"}), "land": frozenset({"LAND"}), "rtl": frozenset({"RTL"}),
                "pilot": frozenset({"ALT_HOLD"})},
    mode_name=ap_mode_name, hover_param="MOT_THST_HOVER", offboard_loss_param="GUID_TIMEOUT",
    takeoff_alt_param=None, interval_p3_must_be_zero=True,
    # ArduPilot sends and takes every parameter as a float; the type it reports is kept
    int_params=frozenset({"GUID_OPTIONS"}), param_bytewise=False,
    handback=("brake", "hold"), handback_with_rc=("brake", "loiter"),
    holds_alone=frozenset({"hold", "brake", "guided"}), hold_escalation=("loiter", "brake", "hold"),
    pilot_throttle=True, pilot_mode="pilot",
    truth_msg=108, imu_msg=27,
)

DIALECTS: dict[str, Dialect] = {d.name: d for d in (PX4, ARDUPILOT)}


def by_name(name: str) -> Dialect:
    """'px4' | 'ardupilot' -> its Dialect (KeyError names the choices)."""
    try:
        return DIALECTS[name]
    except KeyError:
        raise KeyError(f"unknown autopilot {name!r}: choose one of {', '.join(DIALECTS)}") from None


def identify(mav_autopilot: int) -> Dialect | None:
    """HEARTBEAT.autopilot -> the Dialect that speaks it, None for anything else (a GCS, a
    camera, another companion computer: their heartbeats are not an autopilot's)."""
    for d in DIALECTS.values():
        if d.mav_autopilot == mav_autopilot:
            return d
    return None
