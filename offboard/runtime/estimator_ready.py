"""Is the autopilot's own estimate one this law can fly on? Read from what it says of itself.

PX4's ESTIMATOR_STATUS and ArduPilot's EKF_STATUS_REPORT carry the same ESTIMATOR_STATUS_FLAGS
bits. PX4 EKF2 (Ekf::get_ekf_soln_status) sets the horizontal velocity and position bits only
while it fuses a horizontal aid, and fuses GNSS only after its yaw alignment: so those bits
also say it has a heading; CONST_POS_MODE is also set while the vehicle is at rest, so it is
not read. ArduPilot's EKF3 (send_status_report) sets them from its filter status the same way.
Their test ratios (PX4 vel/pos_horiz/mag_ratio, ArduPilot's normalised variances) are below 1
while the innovations sit inside their gates. SYS_STATUS says whether each sensor the
estimate rests on is healthy. Without a GPS (position=False: the link says the autopilot has
none) the estimate this law needs is its attitude and its height: EKF3 then runs in
constant-position mode with no horizontal velocity or position, and those bits and the
horizontal position's ratio are not asked for. Pure: no I/O, no clock.
"""

from __future__ import annotations

import math

ATTITUDE, VEL_HORIZ, POS_HORIZ_REL, POS_HORIZ_ABS, POS_VERT_ABS = 0x1, 0x2, 0x8, 0x10, 0x20
NEEDED_FLAGS = {ATTITUDE: "attitude", VEL_HORIZ: "horizontal velocity", POS_HORIZ_REL: "relative position",
                POS_HORIZ_ABS: "absolute position"}
NEEDED_WITHOUT_POSITION = {ATTITUDE: "attitude", POS_VERT_ABS: "height"}
# MAV_SYS_STATUS_SENSOR bits of what the estimate rests on
SENSORS = {0x1: "gyro", 0x2: "accelerometer", 0x4: "magnetometer", 0x20: "GPS", 0x200000: "AHRS"}
STATUS_GRACE_S = 5.0   # the ready phase waits this long for a first estimator status (s)


def estimator_waits(est, sensors, position: bool = True) -> list[tuple[str, str]]:
    """What the estimate still lacks, as (key, text) pairs (empty: trusted). est: the link's
    EstimatorStatus (None: none received); sensors: its SensorHealth (None: no SYS_STATUS);
    position False: the autopilot has no GPS, attitude and height are all it can have."""
    waits = []
    if est is not None:
        needed = NEEDED_FLAGS if position else NEEDED_WITHOUT_POSITION
        missing = [name for bit, name in needed.items() if not est.flags & bit]
        if missing:
            what = "a heading and position" if position else "an attitude and height"
            waits.append(("estimator heading and position",
                          f"{what} the estimator trusts ({est.source} flags {est.flags}: "
                          f"no {', '.join(missing)})"))
        ratios = (("velocity", est.vel_ratio), ("horizontal position", est.pos_horiz_ratio if position else math.nan),
                  ("heading", est.mag_ratio))
        high = [f"{name} {r:.2f}" for name, r in ratios if math.isfinite(r) and r >= 1.0]
        if high:
            waits.append(("estimator test ratios", f"the estimator's test ratios below 1 ({', '.join(high)})"))
    if sensors is not None:
        used = sensors.present & sensors.enabled
        sick = [name for bit, name in SENSORS.items() if used & bit and not sensors.health & bit]
        if sick:
            waits.append(("sensor health", f"healthy {', '.join(sick)} (SYS_STATUS)"))
    return waits
