"""Simulator ground truth in the autopilot's local NED frame.

PX4 SITL streams HIL_STATE_QUATERNION (lat/lon 1e-7 deg, alt mm AMSL, vx/vy/vz cm/s NED,
attitude_quaternion w,x,y,z, time_usec = boot time); ArduPilot SITL streams SIM_STATE (q1..q4
w,x,y,z, lat/lon degrees as float32 and lat_int/lon_int 1e-7 deg, alt m AMSL, vn/ve/vd m/s, no
time stamp). Positions are converted about GPS_GLOBAL_ORIGIN (the EKF origin, = local (0,0,0));
until one has come, about the first truth sample, anchored to the position estimate of that
moment.

Geodesy: flat earth about the origin on a sphere of radius EARTH_RADIUS_M (WGS-84's equatorial
radius): north = dlat * R, east = dlon * R * cos(lat0), down = -(alt - alt0). At 47 deg latitude
this differs from the ellipsoid's local tangent plane by < 0.2 % of the distance from the origin
(the meridian and prime-vertical radii are 6370 and 6390 km), and from PX4's (R = 6371 km) and
ArduPilot's (6378.1 km) own projections by < 0.12 %: under 1 cm within 5 m of the origin, the
size of the 1e-7 deg (~1.1 cm) quantisation of the integer fields; curvature terms are
(d/R)^2, nothing at these distances.
"""

from __future__ import annotations

import math

from offboard.types import TruthSample, Vec3

EARTH_RADIUS_M = 6378137.0
MSG_HIL_STATE_QUATERNION = 115
MSG_SIM_STATE = 108
MSG_GPS_GLOBAL_ORIGIN = 49  # = dialect.MSG_GPS_GLOBAL_ORIGIN


def geodetic_to_ned(lat_deg: float, lon_deg: float, alt_m: float,
                    lat0_deg: float, lon0_deg: float, alt0_m: float) -> Vec3:
    """Flat-earth local NED (m) of (lat, lon, alt AMSL) about the origin (lat0, lon0, alt0)."""
    dlat = math.radians(lat_deg - lat0_deg)
    dlon = math.radians(((lon_deg - lon0_deg) + 180.0) % 360.0 - 180.0)  # across the antimeridian
    return (dlat * EARTH_RADIUS_M, dlon * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg)), -(alt_m - alt0_m))


def ned_to_geodetic(pos_ned_m: Vec3, lat0_deg: float, lon0_deg: float, alt0_m: float) -> tuple[float, float, float]:
    """The inverse of geodetic_to_ned (for tests and tools)."""
    n, e, d = pos_ned_m
    return (lat0_deg + math.degrees(n / EARTH_RADIUS_M),
            lon0_deg + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(lat0_deg)))), alt0_m - d)


_isfinite = math.isfinite


class TruthTracker:
    """Decodes truth messages into TruthSample; `sample` is the newest (None until one)."""

    def __init__(self):
        self.origin: tuple[float, float, float] | None = None  # (lat deg, lon deg, alt m AMSL)
        self.origin_source = ""                                 # "gps-global-origin" | "anchored"
        self._anchor: Vec3 = (0.0, 0.0, 0.0)                    # local NED of the origin point
        self.sample: TruthSample | None = None
        self.count = 0
        self.dropped = 0

    def on_origin(self, lat_e7: int, lon_e7: int, alt_mm: int) -> bool:
        """GPS_GLOBAL_ORIGIN: local NED (0, 0, 0) from now on."""
        lat, lon, alt = lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3
        if not all(map(_isfinite, (lat, lon, alt))) or abs(lat) > 90.0 or abs(lon) > 180.0:
            return False
        self.origin, self.origin_source, self._anchor = (lat, lon, alt), "gps-global-origin", (0.0, 0.0, 0.0)
        return True

    def _make(self, t_s: float, now_s: float, lat: float, lon: float, alt: float, vel: Vec3,
              q, estimate_pos_ned_m: Vec3 | None) -> TruthSample | None:
        """One truth sample (vel NED m/s, q w,x,y,z) in local NED; None (counted in dropped) if
        a value is not finite, lat/lon is out of range or q is not near unit. Per message, so
        unpacked and checked without generators."""
        try:
            v0, v1, v2 = vel
            q0, q1, q2, q3 = q
            fin = _isfinite
            ok = (fin(t_s) and fin(lat) and fin(lon) and fin(alt) and fin(v0) and fin(v1) and fin(v2)
                  and fin(q0) and fin(q1) and fin(q2) and fin(q3))
        except (TypeError, ValueError):
            ok = False
        if not ok or abs(lat) > 90.0 or abs(lon) > 360.0:
            self.dropped += 1
            return None
        norm = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        if abs(norm - 1.0) > 0.05:
            self.dropped += 1
            return None
        if self.origin is None:
            if estimate_pos_ned_m is None:
                return None  # nothing to anchor to yet
            self.origin, self.origin_source = (lat, lon, alt), "anchored"
            self._anchor = tuple(float(x) for x in estimate_pos_ned_m)
        lat0, lon0, alt0 = self.origin
        n, e, d = geodetic_to_ned(lat, lon, alt, lat0, lon0, alt0)
        a = self._anchor
        s = TruthSample(float(t_s), float(now_s), (n + a[0], e + a[1], d + a[2]),
                        (float(v0), float(v1), float(v2)),
                        (float(q0) / norm, float(q1) / norm, float(q2) / norm, float(q3) / norm))
        self.sample = s
        self.count += 1
        return s

    def on_hil_state_quaternion(self, m, now_s: float, estimate_pos_ned_m: Vec3 | None) -> TruthSample | None:
        return self._make(m.time_usec * 1e-6, now_s, m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3,
                          (m.vx * 0.01, m.vy * 0.01, m.vz * 0.01), tuple(m.attitude_quaternion), estimate_pos_ned_m)

    def on_sim_state(self, m, t_s: float, now_s: float, estimate_pos_ned_m: Vec3 | None) -> TruthSample | None:
        """t_s: the vehicle time to give it (SIM_STATE has none: the newest estimate's)."""
        lat_i, lon_i = getattr(m, "lat_int", 0), getattr(m, "lon_int", 0)
        lat, lon = (lat_i * 1e-7, lon_i * 1e-7) if (lat_i or lon_i) else (m.lat, m.lon)
        return self._make(t_s, now_s, lat, lon, m.alt, (m.vn, m.ve, m.vd), (m.q1, m.q2, m.q3, m.q4),
                          estimate_pos_ned_m)
