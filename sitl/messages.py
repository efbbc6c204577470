"""Telemetry message building (units per MAVLink): what the autopilot reports about itself.

Position, velocity and attitude carry the autopilot's ESTIMATE (truth + its error `ap.estimate`,
sitl.estimate_error); position messages are not sent (a builder returns None) before the
autopilot has a position (sitl.readiness); rates come from the simulated body with the
flavour's gyro noise; the IMUs carry
the body's specific force (FRD) with the flavour's accelerometer noise (HIGHRES_IMU in m/s^2,
RAW_IMU / SCALED_IMU in mG and mrad/s as ArduPilot's GCS_Common sends them). Ground truth:
sitl.ground_truth. Messages are built only when due (never at 1 kHz). Frames: NED, FRD.

Height without a position (SimOptions.gps False, sitl.nogps): AHRS2.altitude is the baro's
height above where it booted (ArduPilot's DCM: baro altitude + home altitude, and no home is
set without a position), VFR_HUD.alt stays 0 (its location is never set without an origin) and
VFR_HUD.climb is the EKF's vertical speed; SCALED_PRESSURE carries the static pressure.
"""

from __future__ import annotations

import math
import random
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.frames import mat_t_vec, quat_to_euler, quat_to_rot
from sitl.geodesy import amsl_m, ned_to_latlon_e7
from sitl.ground_truth import G0_M_S2, GroundTruth
from sitl.vehicle import Vehicle
from sitl.wire import Spec, spec

NAN21 = [math.nan] * 21
Fields = tuple[Any, ...]     # a message's constructor arguments, in its constructor's order


def _message(cls: type) -> Callable[[Callable[[Any, int], Fields | None]], Callable[[Any, int], Any]]:
    """Decorate a fields builder (self, t_us) -> constructor arguments of `cls` or None: the
    method becomes the message builder (returns `cls(*fields)` or None) and keeps the fields
    builder and the class's wire Spec for the endpoint's fast path (sitl.wire), which encodes
    the same arguments without building the pymavlink object."""
    def deco(fields: Callable[[Any, int], Fields | None]) -> Callable[[Any, int], Any]:
        def build(self: Any, t_us: int) -> Any:
            f = fields(self, t_us)
            return None if f is None else cls(*f)
        build.__name__, build.__doc__ = fields.__name__, fields.__doc__
        build.fields, build.spec = fields, spec(cls)      # type: ignore[attr-defined]
        return build
    return deco


def _mg_cast(a_m_s2: float) -> int:
    """m/s^2 -> milli-g, truncated toward zero as ArduPilot's C cast to int16 does."""
    return max(-32768, min(32767, int(a_m_s2 * 1000.0 / G0_M_S2)))

PREARM_CHECK = 0x1000_0000      # MAV_SYS_STATUS_PREARM_CHECK
SENSOR_GPS = 0x20               # MAV_SYS_STATUS_SENSOR_GPS
# EKF_STATUS_REPORT flags (ArduPilot's nav filter status)
EKF_ATT, EKF_VEL_H, EKF_VEL_V, EKF_POS_H_REL, EKF_POS_H_ABS, EKF_POS_V_ABS = 1, 2, 4, 8, 16, 32
EKF_CONST_POS, EKF_PRED_H_REL, EKF_PRED_H_ABS = 128, 256, 512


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
            "RAW_IMU": self.raw_imu, "SCALED_IMU": self.scaled_imu, "GPS_RAW_INT": self.gps_raw_int,
            "EKF_STATUS_REPORT": self.ekf_status_report, "RC_CHANNELS": self.rc_channels,
            "ESTIMATOR_STATUS": self.estimator_status, "VFR_HUD": self.vfr_hud, "AHRS2": self.ahrs2,
            "SCALED_PRESSURE": self.scaled_pressure,
        }
        self._boot_d_m = vehicle.body.x[2]      # where the baro was zeroed (NED down, m)
        self._boot_ne_m = (vehicle.body.x[0], vehicle.body.x[1])   # PX4's fake position without a GPS
        truth = GroundTruth(vehicle)
        self.builders.update({"HIL_STATE_QUATERNION": truth.hil_state_quaternion,
                              "SIM_STATE": truth.sim_state, "GPS_GLOBAL_ORIGIN": self.gps_global_origin})
        self._truth = truth
        # name -> (fields builder, wire Spec) for the builders above that have one (not truth's)
        self.fields: dict[str, tuple[Callable[[int], Fields | None], Spec]] = {}
        for name, b in self.builders.items():
            fn = getattr(getattr(b, "__func__", None), "fields", None)
            if fn is not None:
                self.fields[name] = (fn.__get__(self), b.__func__.spec)

    def build(self, name: str, t_us: int) -> Any:
        """The message `name` now, or None when the autopilot would not send it yet."""
        return self.builders[name](t_us)

    def _has_position(self) -> bool:
        return self.ap.ready.position(self.ap.t_s)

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
    @_message(mavlink.MAVLink_heartbeat_message)
    def heartbeat(self, t_us: int) -> Fields | None:
        ap = self.ap
        status = ap.system_status()
        if self.vehicle.crashed:
            status = mavlink.MAV_STATE_CRITICAL
        return (mavlink.MAV_TYPE_QUADROTOR, ap.MAV_AUTOPILOT,
                ap.base_mode(), ap.custom_mode(), status, 3)

    @_message(mavlink.MAVLink_attitude_message)
    def attitude(self, t_us: int) -> Fields | None:
        roll, pitch, yaw = quat_to_euler(self.ap.estimate.q(self.vehicle.body.x))
        p, q, r = self._gyro()
        return (self._ms(t_us), roll, pitch, yaw, p, q, r)

    @_message(mavlink.MAVLink_attitude_quaternion_message)
    def attitude_quaternion(self, t_us: int) -> Fields | None:
        p, q, r = self._gyro()
        return (self._ms(t_us), *self.ap.estimate.q(self.vehicle.body.x), p, q, r,
                (0.0, 0.0, 0.0, 0.0))

    @_message(mavlink.MAVLink_highres_imu_message)
    def highres_imu(self, t_us: int) -> Fields | None:
        f = self.vehicle.last_specific_force_frd
        sd = self._acc_sd
        g = self._noise.gauss
        p, q, r = self._gyro()
        alt = amsl_m(self.vehicle.body.x[2])
        return (
            t_us, f[0] + g(0.0, sd[0]), f[1] + g(0.0, sd[1]), f[2] + g(0.0, sd[2]), p, q, r,
            0.21, 0.01, 0.42, 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588, 0.0, alt, 20.0,
            0x1FFF, 0)

    def _local_estimate(self) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
        """The local position (m) and velocity (m/s) estimate, NED; None while the autopilot
        sends none. Without a GPS a flavour with FAKE_POSITION_WITHOUT_GPS (PX4: its stream
        sends every local position, valid or not) still sends one: north and east held at its
        boot point (the real SIH's wandered by tens of metres), no horizontal velocity, the
        height its own."""
        x = self.vehicle.body.x
        if self._has_position():
            return self._est(), self.ap.estimate.vel(x)
        if self.ap.ready.gps or not self.ap.FAKE_POSITION_WITHOUT_GPS:
            return None
        vd = self.ap.estimate.vel(x)[2]
        return (self._boot_ne_m[0], self._boot_ne_m[1], self._est()[2]), (0.0, 0.0, vd)

    @_message(mavlink.MAVLink_local_position_ned_message)
    def local_position(self, t_us: int) -> Fields | None:
        e = self._local_estimate()
        if e is None:
            return None
        return (self._ms(t_us), *e[0], *e[1])

    @_message(mavlink.MAVLink_odometry_message)
    def odometry(self, t_us: int) -> Fields | None:
        e = self._local_estimate()
        if e is None:
            return None
        x = self.vehicle.body.x
        (pn, pe, pd), vel = e
        est = self.ap.estimate
        q_wxyz = est.q(x)
        # velocity in the child frame (body FRD): R^T v
        bx, by, bz = mat_t_vec(quat_to_rot(q_wxyz), vel)
        p, q, r = self._gyro()
        return (
            t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD, pn, pe, pd,
            q_wxyz, bx, by, bz, p, q, r, NAN21, NAN21, 0, mavlink.MAV_ESTIMATOR_TYPE_NAIVE, 100)

    @_message(mavlink.MAVLink_sys_status_message)
    def sys_status(self, t_us: int) -> Fields | None:
        """Sensors present/enabled/healthy; GPS healthy once it has a fix, PREARM_CHECK once the
        pre-arm checks pass (what ground stations show as "ready to arm")."""
        ap, s = self.ap, 0x0020_FC2F
        if not ap.ready.gps:
            s &= ~SENSOR_GPS    # no GPS configured: not present, not enabled
        health = s if ap.ready.gps_fix(ap.t_s) else s & ~SENSOR_GPS
        if ap.ready.prearm(ap.t_s):
            health |= PREARM_CHECK
        return (s | PREARM_CHECK, s | PREARM_CHECK, health, 250, 16200,
                1000, 90, 0, 0, 0, 0, 0, 0)

    @_message(mavlink.MAVLink_gps_raw_int_message)
    def gps_raw_int(self, t_us: int) -> Fields | None:
        """The GPS receiver: no fix (fix_type 1, 0 satellites) until it has one, then 3D (3);
        without a GPS, NO_GPS (fix_type 0: AP_GPS sends its empty first instance)."""
        ap = self.ap
        if not ap.ready.gps:   # PX4 streams it only from a GPS driver's data
            return None if ap.FAKE_POSITION_WITHOUT_GPS else (0, 0, 0, 0, 0, 65535, 65535, 0, 0, 0)
        if not ap.ready.gps_fix(ap.t_s):
            return (t_us, 1, 0, 0, 0, 65535, 65535, 65535, 65535, 0)
        x = self.vehicle.body.x
        pn, pe, pd = self._est()
        lat, lon = ned_to_latlon_e7(pn, pe)
        vel = math.hypot(x[3], x[4])
        cog = math.degrees(math.atan2(x[4], x[3])) % 360.0
        return (t_us, 3, lat, lon, int(amsl_m(pd) * 1000), 70, 110,
                int(vel * 100), int(cog * 100) % 36000, 10)

    @_message(mavlink.MAVLink_ekf_status_report_message)
    def ekf_status_report(self, t_us: int) -> Fields | None:
        """ArduPilot's EKF flags: attitude and vertical only (constant-position mode) before it
        uses GPS, then horizontal velocity and relative/absolute position. Without a GPS: none
        before the yaw alignment, then attitude and vertical only for good."""
        ap = self.ap
        if not ap.ready.gps and not ap.ready.prearm(ap.t_s):
            flags = 0           # without a GPS: not healthy (no flag) until its yaw alignment
        elif ap.ready.position(ap.t_s):
            flags = EKF_ATT | EKF_VEL_H | EKF_VEL_V | EKF_POS_H_REL | EKF_POS_H_ABS | EKF_POS_V_ABS \
                | EKF_PRED_H_REL | EKF_PRED_H_ABS
        else:
            flags = EKF_ATT | EKF_VEL_V | EKF_POS_V_ABS | EKF_CONST_POS
        return (flags, 0.02, 0.01, 0.01, 0.01, 0.0, 0.0)

    @_message(mavlink.MAVLink_estimator_status_message)
    def estimator_status(self, t_us: int) -> Fields | None:
        """PX4's EKF2 summary (Ekf::get_ekf_soln_status): before its heading and position only
        tilt, vertical velocity and height, in constant-position mode; then bits 0-9, with
        CONST_POS_MODE while the vehicle is at rest (landed, disarmed). Test ratios and
        accuracies inside what PX4 1.18 SIH reports at hover."""
        ap, t = self.ap, self.ap.t_s
        if not (ap.ready.heading(t) and ap.ready.position(t)):
            flags = EKF_ATT | EKF_VEL_V | EKF_POS_V_ABS | EKF_CONST_POS
        elif self.vehicle.landed and not ap.armed:
            flags = 0x3FF
        else:
            flags = 0x3FF & ~EKF_CONST_POS
        return (t_us, flags, 0.05, 0.02, 0.02, 0.08, 0.04, math.nan, 0.29, 0.06)

    @_message(mavlink.MAVLink_rc_channels_message)
    def rc_channels(self, t_us: int) -> Fields | None:
        """RC input as the flavour reports it (AutopilotBase.rc_input); None: not sent."""
        rc = self.ap.rc_input()
        if rc is None:
            return None
        return (self._ms(t_us), rc[0], *rc[1], rc[2])

    def gps_global_origin(self, t_us: int) -> Any:
        """The EKF origin, once the autopilot has set it (with its first position)."""
        return self._truth.gps_global_origin(t_us) if self._has_position() else None

    @_message(mavlink.MAVLink_raw_imu_message)
    def raw_imu(self, t_us: int) -> Fields | None:
        """ArduPilot RAW_IMU (GCS_Common send_raw_imu): accel * 1000 / GRAVITY_MSS (mG, FRD
        specific force), gyro * 1000 (mrad/s), C-cast to int16; mag in mgauss."""
        f, (p, q, r) = self._accel(), self._gyro()
        mg = _mg_cast
        return (t_us, mg(f[0]), mg(f[1]), mg(f[2]), int(p * 1000),
                int(q * 1000), int(r * 1000), 200, 10, 420, 0, 2500)

    @_message(mavlink.MAVLink_scaled_imu_message)
    def scaled_imu(self, t_us: int) -> Fields | None:
        """ArduPilot SCALED_IMU: the same units as RAW_IMU, stamped with time_boot_ms."""
        f, (p, q, r) = self._accel(), self._gyro()
        mg = _mg_cast
        return (self._ms(t_us), mg(f[0]), mg(f[1]), mg(f[2]), int(p * 1000),
                int(q * 1000), int(r * 1000), 200, 10, 420, 2500)

    def _accel(self) -> tuple[float, float, float]:
        """Specific force (m/s^2, FRD) as the accelerometer reads it."""
        f = self.vehicle.last_specific_force_frd
        sd = self._acc_sd
        g = self._noise.gauss
        return (f[0] + g(0.0, sd[0]), f[1] + g(0.0, sd[1]), f[2] + g(0.0, sd[2]))

    @_message(mavlink.MAVLink_extended_sys_state_message)
    def extended_sys_state(self, t_us: int) -> Fields | None:
        return (0, self.ap.landed_state)

    @_message(mavlink.MAVLink_global_position_int_message)
    def global_position(self, t_us: int) -> Fields | None:
        if not self._has_position():
            return None
        x = self.vehicle.body.x
        pn, pe, pd = self._est()
        lat, lon = ned_to_latlon_e7(pn, pe)
        est = self.ap.estimate
        hdg = math.degrees(quat_to_euler(est.q(x))[2])
        vn, ve, vd = est.vel(x)
        rel = self.ap.home_ned[2] - pd
        return (
            self._ms(t_us), lat, lon, int(amsl_m(pd) * 1000), int(rel * 1000),
            int(vn * 100), int(ve * 100), int(vd * 100), int((hdg % 360.0) * 100))

    @_message(mavlink.MAVLink_vfr_hud_message)
    def vfr_hud(self, t_us: int) -> Fields | None:
        """Ground speed, heading, throttle (%), altitude (m AMSL; 0 without a position) and the
        estimate's climb rate (m/s, up)."""
        x = self.vehicle.body.x
        est = self.ap.estimate
        vn, ve, vd = est.vel(x)
        pos = self._has_position()
        hdg = math.degrees(quat_to_euler(est.q(x))[2]) % 360.0
        return (0.0, math.hypot(vn, ve) if pos else 0.0, int(hdg) % 360,
                int(round(max(0.0, min(1.0, self.vehicle.thrust_sp)) * 100)),
                amsl_m(self._est()[2]) if pos else 0.0, -vd)

    @_message(mavlink.MAVLink_ahrs2_message)
    def ahrs2(self, t_us: int) -> Fields | None:
        """ArduPilot's second attitude (DCM) and its location: without a position, lat/lon 0 and
        the baro's height above its boot point (m); with one, the altitude AMSL."""
        x = self.vehicle.body.x
        roll, pitch, yaw = quat_to_euler(self.ap.estimate.q(x))
        if not self._has_position():
            return (roll, pitch, yaw, self._boot_d_m - x[2], 0, 0)
        lat, lon = ned_to_latlon_e7(*self._est()[:2])
        return (roll, pitch, yaw, amsl_m(self._est()[2]), lat, lon)

    @_message(mavlink.MAVLink_scaled_pressure_message)
    def scaled_pressure(self, t_us: int) -> Fields | None:
        """Static pressure (hPa, standard atmosphere at the true altitude) and temperature (cdegC)."""
        alt = amsl_m(self.vehicle.body.x[2])
        return (self._ms(t_us), 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588, 0.0, 2000, 0)

    @_message(mavlink.MAVLink_home_position_message)
    def home_position(self, t_us: int) -> Fields | None:
        if not self._has_position():
            return None
        h = self.ap.home_ned
        lat, lon = ned_to_latlon_e7(h[0], h[1])
        return (lat, lon, int(amsl_m(h[2]) * 1000),
                h[0], h[1], h[2], (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, t_us)

    @_message(mavlink.MAVLink_attitude_target_message)
    def attitude_target(self, t_us: int) -> Fields | None:
        v = self.vehicle
        return (self._ms(t_us), 0 if v.attitude_mode else 128,
                v.q_target, *v.rate_ff, v.thrust_sp)

    @_message(mavlink.MAVLink_autopilot_version_message)
    def autopilot_version(self, t_us: int) -> Fields | None:
        ap = self.ap
        return (ap.CAPABILITIES, ap.SW_VERSION, 0, 0, 0, [0] * 8,
                [0] * 8, [0] * 8, 0, 0, 1000 + self._seed)
