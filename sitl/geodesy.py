"""Where the simulated world is on Earth: the EKF origin / home, and local NED -> lat/lon/alt.

A flat-Earth (equirectangular) map about the origin on a sphere of the WGS-84 equatorial
radius: exact enough over the few hundred metres a test flies (what the SITLs' own local
projections do to well below a millimetre there).
"""

from __future__ import annotations

import math

# PX4's default SITL home (Zurich), also used for the ArduPilot flavour
HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_AMSL_M = 47.397742, 8.545594, 488.0
EARTH_RADIUS_M = 6378137.0


def ned_to_latlon_deg(pn_m: float, pe_m: float) -> tuple[float, float]:
    """Latitude and longitude (deg) of a local NED north/east offset (m) from the origin."""
    lat = HOME_LAT_DEG + math.degrees(pn_m / EARTH_RADIUS_M)
    lon = HOME_LON_DEG + math.degrees(pe_m / (EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT_DEG))))
    return lat, lon


def ned_to_latlon_e7(pn_m: float, pe_m: float) -> tuple[int, int]:
    """Latitude and longitude in 1e-7 deg (MAVLink int32), truncated toward zero."""
    lat, lon = ned_to_latlon_deg(pn_m, pe_m)
    return int(lat * 1e7), int(lon * 1e7)


def amsl_m(down_m: float) -> float:
    """Altitude above mean sea level (m) of a local NED down coordinate (m)."""
    return HOME_ALT_AMSL_M - down_m
