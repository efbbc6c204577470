"""Ground-truth messages, as the real SITLs send them on request, and the EKF origin.

- PX4 SITL: HIL_STATE_QUATERNION (115): the simulator's true attitude quaternion, body rates
  (rad/s), lat/lon (1e-7 deg), alt (mm AMSL), vx/vy/vz (cm/s, NED), xacc..zacc (mG, FRD
  specific force). (../shared/AUTOPILOTS.md, PX4 "Ground truth in SITL".)
- ArduPilot SITL: SIM_STATE (108): q1..q4 (w, x, y, z), roll/pitch/yaw (rad), xacc..zacc (m/s^2,
  FRD specific force), x/y/zgyro (rad/s), lat/lon (deg, float32: ~0.4 m resolution, so also
  lat_int/lon_int in 1e-7 deg), alt (m AMSL), vn/ve/vd (m/s). (AUTOPILOTS.md, ArduCopter.)
- GPS_GLOBAL_ORIGIN (49): the EKF origin = the world origin of the simulation (NED (0, 0, 0)),
  latitude/longitude 1e-7 deg, altitude mm AMSL.
Truth carries no sensor noise and no estimate error: it is what a test judges by.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.frames import quat_to_euler
from sitl.geodesy import HOME_ALT_AMSL_M, HOME_LAT_DEG, HOME_LON_DEG, amsl_m, ned_to_latlon_deg
from sitl.vehicle import Vehicle

G0_M_S2 = 9.80665    # 1 g for the mG fields


def _i16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


def mg(a_m_s2: float) -> int:
    """m/s^2 -> int16 milli-g."""
    return _i16(a_m_s2 / G0_M_S2 * 1000.0)


class GroundTruth:
    """Builds the truth messages from the simulated body (not from the autopilot's estimate)."""

    def __init__(self, vehicle: Vehicle):
        self.vehicle = vehicle

    def hil_state_quaternion(self, t_us: int) -> Any:
        b = self.vehicle.body
        x = b.x
        lat, lon = ned_to_latlon_deg(x[0], x[1])
        f = self.vehicle.last_specific_force_frd
        return mavlink.MAVLink_hil_state_quaternion_message(
            t_us, (x[6], x[7], x[8], x[9]), x[10], x[11], x[12],
            int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(amsl_m(x[2]) * 1000.0)),
            _i16(x[3] * 100.0), _i16(x[4] * 100.0), _i16(x[5] * 100.0), 0, 0,
            mg(f[0]), mg(f[1]), mg(f[2]))

    def sim_state(self, t_us: int) -> Any:
        x = self.vehicle.body.x
        q = (x[6], x[7], x[8], x[9])
        roll, pitch, yaw = quat_to_euler(q)
        lat, lon = ned_to_latlon_deg(x[0], x[1])
        f = self.vehicle.last_specific_force_frd
        return mavlink.MAVLink_sim_state_message(
            q[0], q[1], q[2], q[3], roll, pitch, yaw, f[0], f[1], f[2], x[10], x[11], x[12],
            lat, lon, amsl_m(x[2]), 0.0, 0.0, x[3], x[4], x[5],
            int(round(lat * 1e7)), int(round(lon * 1e7)))

    @staticmethod
    def gps_global_origin(t_us: int) -> Any:
        return mavlink.MAVLink_gps_global_origin_message(
            int(round(HOME_LAT_DEG * 1e7)), int(round(HOME_LON_DEG * 1e7)),
            int(round(HOME_ALT_AMSL_M * 1000.0)), t_us)
