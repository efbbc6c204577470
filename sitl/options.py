"""Options of one simulated vehicle that are not autopilot parameters (no PARAM_VALUE for them).

rc_present: an RC transmitter is connected and its sticks are centred (ArduPilot LOITER /
    POSHOLD / ALT_HOLD hold height; RC_CHANNELS is streamed; PX4's offboard-loss action becomes
    COM_OBL_RC_ACT). False (the SITLs' default, no RC): the throttle stick reads low.
boot_position_delay_s: sim seconds from boot until the autopilot has a position estimate
    (LOCAL_POSITION_NED, GLOBAL_POSITION_INT, GPS_GLOBAL_ORIGIN start; arming in modes that need
    a position is refused before). None: the flavour's default (ArduPilot 40 s, PX4 0 s).
signing_key: 32-byte MAVLink 2 signing key; with it, incoming messages must be signed with it
    (unsigned or wrongly signed ones are dropped and counted) and every output is signed.
hold_fault: the flavour's name of a hold mode ('BRAKE', 'AUTO.LOITER', ...) that fails to hold
    once external setpoints have flown the vehicle: it descends at HOLD_FAULT_DESCENT_M_S
    (as ArduPilot's LOITER does with its throttle stick low), so a hand-back's hold watch can be
    shown to catch it. None: every mode flies as the flavour does.
foreign_heartbeat: (sysid, compid) of a second system whose HEARTBEAT the vehicle's link also
    carries (compid 1: a second autopilot of the same flavour, with decoy telemetry; otherwise a
    GCS), so a client can show it ignores systems other than the one it identified.
estimate_errors: how the autopilot's estimate errs (sitl.estimate_error): "recorded" (position,
    velocity and heading errors fitted to the real SITLs' recordings, the default: a law is
    judged on an estimate as wrong as the real autopilots'), "position" (a position wander
    only) or "none" (the estimate is the truth, for tests whose subject needs an exact one).
gps: the autopilot has a GPS. False: the real SITLs run without one (ArduCopter nogps.parm:
    SIM_GPS1_ENABLE 0, GPS1_TYPE 0, EKF3 on IMU, baro and compass; sitl.nogps): no position,
    no origin, no position messages, baro height, and the modes that need a position refused.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.estimate_error import check_mode


@dataclass(frozen=True)
class SimOptions:
    rc_present: bool = False
    boot_position_delay_s: float | None = None
    signing_key: bytes | None = None
    foreign_heartbeat: tuple[int, int] | None = None
    hold_fault: str | None = None
    estimate_errors: str = "recorded"
    gps: bool = True

    def __post_init__(self) -> None:
        d = self.boot_position_delay_s
        if d is not None and not (d >= 0.0 and d < 1e6):
            raise ValueError(f"boot_position_delay_s must be >= 0, got {d!r}")
        k = self.signing_key
        if k is not None and (not isinstance(k, (bytes, bytearray)) or len(k) != 32):
            raise ValueError("signing_key must be 32 bytes")
        f = self.foreign_heartbeat
        if f is not None and (len(f) != 2 or not all(isinstance(v, int) and 0 < v < 256 for v in f)):
            raise ValueError(f"foreign_heartbeat must be (sysid, compid) in 1..255, got {f!r}")
        check_mode(self.estimate_errors)
