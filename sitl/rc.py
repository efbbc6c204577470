"""The emulated ArduCopter's RC input and what its throttle stick asks for.

ArduCopter's SITL always has RC input: with no transmitter, its own (RC_CHANNELS of the real
4.7-dev SITL: eight channels, RSSI 255, sticks centred, throttle at the bottom, the mode switch
on channel 5 and channel 8 high); with a pilot, the throttle at mid-stick. The pilot-stick
modes (LOITER, POSHOLD, ALT_HOLD) take their climb rate from the throttle channel
RCMAP_THROTTLE as Copter::get_pilot_desired_climb_rate does: RC_Channel::pwm_to_range_dz
(RCn_MIN, RCn_MAX, RCn_DZ) to 0..1000, zero within THR_DZ of mid-stick (500), PILOT_SPEED_DN
(or PILOT_SPEED_UP when 0) below it and PILOT_SPEED_UP above, scaled. Units: us, cm/s in the
parameters, m/s out.
"""

from __future__ import annotations

from typing import Callable

SITL_RC_US = (1500, 1500, 1000, 1500, 1800, 1000, 1000, 1800)
PILOT_RC_US = (1500, 1500, 1500, 1500, 1800, 1000, 1000, 1800)
RC_CHANNELS_MAX = 18
RSSI_UNKNOWN = 255


def rc_channels(pilot: bool) -> tuple[int, tuple[int, ...], int]:
    """(chancount, chan1..18_raw us, rssi) of the SITL's RC input."""
    us = PILOT_RC_US if pilot else SITL_RC_US
    return len(us), us + (0,) * (RC_CHANNELS_MAX - len(us)), RSSI_UNKNOWN


def throttle_in(pwm_us: float, min_us: float, max_us: float, dead_zone_us: float) -> float:
    """RC_Channel::pwm_to_range_dz: throttle PWM (us) -> the 0..1000 control input."""
    r = min(max(pwm_us, min_us), max_us)
    low = min_us + dead_zone_us
    return 1000.0 * (r - low) / (max_us - low) if r > low and max_us > low else 0.0


def pilot_speed_dn_m_s(p: Callable[[str], float]) -> float:
    """Full-down stick descent rate (m/s): PILOT_SPEED_DN, or PILOT_SPEED_UP when 0 (cm/s)."""
    dn = p("PILOT_SPEED_DN")
    return (dn if dn > 0 else p("PILOT_SPEED_UP")) / 100.0


def pilot_climb_m_s(raw_us: tuple[int, ...], p: Callable[[str], float]) -> float:
    """The climb rate (m/s, up; negative: descend) the throttle stick in raw_us asks for."""
    ch = int(p("RCMAP_THROTTLE"))
    if not 1 <= ch <= 4:
        return 0.0   # a channel without RCn_* in the table: treated as no stick input
    c = throttle_in(raw_us[ch - 1], p(f"RC{ch}_MIN"), p(f"RC{ch}_MAX"), p(f"RC{ch}_DZ"))
    dz = min(max(p("THR_DZ"), 0.0), 400.0)
    top, bottom = 500.0 + dz, 500.0 - dz
    if c < bottom:
        return pilot_speed_dn_m_s(p) * (c - bottom) / bottom
    if c > top:
        return p("PILOT_SPEED_UP") / 100.0 * (c - top) / (1000.0 - top)
    return 0.0
