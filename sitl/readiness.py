"""Boot readiness of the emulated autopilot: when its GPS has a fix, when pre-arm checks pass and
when its EKF has a position (and an origin), all on the simulated clock since boot.

Real ArduCopter SITL (../shared/AUTOPILOTS.md, ArduCopter section): pre-arm checks pass ~25 s
after boot and LOCAL_POSITION_NED starts ~40 s after boot ("EKF3 IMU0 is using GPS"). The
fractions below keep those proportions when a test shortens `boot_position_delay_s`.

The heading: PX4 SIH streams LOCAL_POSITION_NED from boot but says "Preflight Fail: no heading
reference" for its first seconds; until then its EKF2 reports no horizontal position in
ESTIMATOR_STATUS (GNSS fusion starts only after the yaw alignment). A shortened position delay
shortens the heading's too (never later than the position).

Without a GPS (SimOptions.gps False; ArduCopter SITL with nogps.parm, AUTOPILOTS.md): "EKF3 IMU0
MAG0 initial yaw alignment complete" about 5 s after boot, then the pre-arm checks of the modes
that need no position pass; the GPS never has a fix and the EKF never has a position or an
origin. A given position delay stands for that alignment time instead.
"""

from __future__ import annotations

PREARM_FRACTION = 25.0 / 40.0     # pre-arm passes at this fraction of the position delay
GPS_FIX_FRACTION = 0.25           # the GPS reports a 3D fix from here (SITL GPS: within seconds)
NO_GPS_ALIGN_S = 5.0              # without a GPS: EKF3's yaw alignment after boot
NEVER_S = float("inf")


class Readiness:
    """Times (s since boot) at which each readiness step is reached."""

    def __init__(self, position_delay_s: float, heading_delay_s: float = 0.0, gps: bool = True,
                 align_s: float = NO_GPS_ALIGN_S):
        self.gps = gps
        if gps:
            self.position_s = position_delay_s
            self.heading_s = heading_delay_s
            self.prearm_s = position_delay_s * PREARM_FRACTION
            self.gps_fix_s = position_delay_s * GPS_FIX_FRACTION
        else:
            self.position_s = self.gps_fix_s = NEVER_S
            self.heading_s = self.prearm_s = align_s

    def position(self, t_s: float) -> bool:
        """The EKF has a horizontal position and an origin."""
        return t_s >= self.position_s

    def heading(self, t_s: float) -> bool:
        """The EKF has aligned its yaw (a heading reference)."""
        return t_s >= self.heading_s

    def prearm(self, t_s: float) -> bool:
        """The pre-arm checks of a mode that needs no position pass (with a GPS: any mode's,
        once the position follows)."""
        return t_s >= self.prearm_s

    def gps_fix(self, t_s: float) -> bool:
        return t_s >= self.gps_fix_s
