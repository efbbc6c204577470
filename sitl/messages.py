"""Telemetry message building (units per MAVLink): what the autopilot reports about itself.

Position messages carry the autopilot's ESTIMATE (truth + its position error `ap.wander`);
attitude and rates come from the simulated body with the flavour's gyro noise; the IMU carries
the body's specific force with the flavour's accelerometer noise. Messages are built only when
due (never at 1 kHz). Frames: NED world, FRD body.
"""

from __future__ import annotations

import math
import random
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.frames import mat_t_vec, quat_to_euler, quat_to_rot
from sitl.geodesy import amsl_m, ned_to_latlon_e7
from sitl.vehicle import Vehicle

NAN21 = [math.nan] * 21


class Telemetry:
    """Builds each streamable message from the vehicle and its autopilot at a time (us)."""

    def __init__(self, vehicle: Vehicle, ap: Any, noise: random.Random, seed: int):
        self.vehicle = vehicle
        self.ap = ap
        self._noise = noise
        self._seed = seed
        vp = vehicle.p
        self._gyro_sd = vp.gyro_noise_std_rad_s
        self._acc_sd = vp.accel_noise_std_m_s2
        self.builders: dict[str, Callable[[int], Any]] = {
            "HEARTBEAT": self.heartbeat, "ATTITUDE": self.attitude,
            "ATTITUDE_QUATERNION": self.attitude_quaternion, "HIGHRES_IMU": self.highres_imu,
            "LOCAL_POSITION_NED": self.local_position, "ODOMETRY": self.odometry,
            "SYS_STATUS": self.sys_status, "EXTENDED_SYS_STATE": self.extended_sys_state,
            "GLOBAL_POSITION_INT": self.global_position, "HOME_POSITION": self.home_position,
            "ATTITUDE_TARGET": self.attitude_target, "AUTOPILOT_VERSION": self.autopilot_version,
        }

    def build(self, name: str, t_us: int) -> Any:
        return self.builders[name](t_us)

    # --- shared pieces ----------------------------------------------------------------------
    @staticmethod
    def _ms(t_us: int) -> int:
        return (t_us // 1000) & 0xFFFFFFFF

    def _gyro(self) -> tuple[float, float, float]:
        """Body rates (rad/s, FRD) as the gyro reads them."""
        x = self.vehicle.body.x
        sd = self._gyro_sd
        g = self._noise.gauss
        return (x[10] + (g(0.0, sd[0]) if sd[0] else 0.0), x[11] + (g(0.0, sd[1]) if sd[1] else 0.0),
                x[12] + (g(0.0, sd[2]) if sd[2] else 0.0))

    def _est(self) -> tuple[float, float, float]:
        """The autopilot's position estimate (m, NED)."""
        x = self.vehicle.body.x
        w = self.ap.wander
        return (x[0] + w[0], x[1] + w[1], x[2] + w[2])

    # --- builders ---------------------------------------------------------------------------
    def heartbeat(self, t_us: int) -> Any:
        ap = self.ap
        status = mavlink.MAV_STATE_ACTIVE if ap.armed else mavlink.MAV_STATE_STANDBY
        if self.vehicle.crashed:
            status = mavlink.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, ap.MAV_AUTOPILOT,
                                                 ap.base_mode(), ap.custom_mode(), status, 3)

    def attitude(self, t_us: int) -> Any:
        x = self.vehicle.body.x
        roll, pitch, yaw = quat_to_euler((x[6], x[7], x[8], x[9]))
        p, q, r = self._gyro()
        return mavlink.MAVLink_attitude_message(self._ms(t_us), roll, pitch, yaw, p, q, r)

    def attitude_quaternion(self, t_us: int) -> Any:
        x = self.vehicle.body.x
        p, q, r = self._gyro()
        return mavlink.MAVLink_attitude_quaternion_message(self._ms(t_us), x[6], x[7], x[8], x[9], p, q, r,
                                                           (0.0, 0.0, 0.0, 0.0))

    def highres_imu(self, t_us: int) -> Any:
        f = self.vehicle.last_specific_force_frd
        sd = self._acc_sd
        g = self._noise.gauss
        p, q, r = self._gyro()
        alt = amsl_m(self.vehicle.body.x[2])
        return mavlink.MAVLink_highres_imu_message(
            t_us, f[0] + g(0.0, sd[0]), f[1] + g(0.0, sd[1]), f[2] + g(0.0, sd[2]), p, q, r,
            0.21, 0.01, 0.42, 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588, 0.0, alt, 20.0,
            0x1FFF, 0)

    def local_position(self, t_us: int) -> Any:
        x = self.vehicle.body.x
        pn, pe, pd = self._est()
        return mavlink.MAVLink_local_position_ned_message(self._ms(t_us), pn, pe, pd, x[3], x[4], x[5])

    def odometry(self, t_us: int) -> Any:
        x = self.vehicle.body.x
        pn, pe, pd = self._est()
        q_wxyz = (x[6], x[7], x[8], x[9])
        # velocity in the child frame (body FRD): R^T v
        bx, by, bz = mat_t_vec(quat_to_rot(q_wxyz), (x[3], x[4], x[5]))
        p, q, r = self._gyro()
        return mavlink.MAVLink_odometry_message(
            t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, pn, pe, pd,
            q_wxyz, bx, by, bz, p, q, r, NAN21, NAN21, 0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)

    def sys_status(self, t_us: int) -> Any:
        s = 0x0020_FC2F
        return mavlink.MAVLink_sys_status_message(s, s, s, 250, 16200, 1000, 90, 0, 0, 0, 0, 0, 0)

    def extended_sys_state(self, t_us: int) -> Any:
        return mavlink.MAVLink_extended_sys_state_message(0, self.ap.landed_state)

    def global_position(self, t_us: int) -> Any:
        x = self.vehicle.body.x
        pn, pe, pd = self._est()
        lat, lon = ned_to_latlon_e7(pn, pe)
        hdg = math.degrees(quat_to_euler((x[6], x[7], x[8], x[9]))[2])
        rel = self.ap.home_ned[2] - pd
        return mavlink.MAVLink_global_position_int_message(
            self._ms(t_us), lat, lon, int(amsl_m(pd) * 1000), int(rel * 1000),
            int(x[3] * 100), int(x[4] * 100), int(x[5] * 100), int((hdg % 360.0) * 100))

    def home_position(self, t_us: int) -> Any:
        h = self.ap.home_ned
        lat, lon = ned_to_latlon_e7(h[0], h[1])
        return mavlink.MAVLink_home_position_message(lat, lon, int(amsl_m(h[2]) * 1000),
                                                     h[0], h[1], h[2], (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                                                     t_us)

    def attitude_target(self, t_us: int) -> Any:
        v = self.vehicle
        return mavlink.MAVLink_attitude_target_message(self._ms(t_us), 0 if v.attitude_mode else 128,
                                                       v.q_target, *v.rate_ff, v.thrust_sp)

    def autopilot_version(self, t_us: int) -> Any:
        ap = self.ap
        return mavlink.MAVLink_autopilot_version_message(ap.CAPABILITIES, ap.SW_VERSION, 0, 0, 0, [0] * 8,
                                                         [0] * 8, [0] * 8, 0, 0, 1000 + self._seed)
