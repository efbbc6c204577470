"""Sample assembly and validation, written once for every link.

An Observation is made from an attitude sample (quaternion + body rates, vehicle time t_s)
paired with the newest position/velocity estimate whose vehicle time is within vel_max_age_s,
and, when one is within imu_max_age_s, the newest IMU specific force. Every observation carries
t_s (vehicle time, s) and t_host_s (the now_s of the poll that produced it, driving clock).

The duplicate and reboot rule: an attitude sample not newer than the last one made is a
duplicate or reordered and is dropped, unless it is more than REBOOT_JUMP_S older (the
autopilot rebooted: its clock restarted), which is accepted. Samples with non-finite or
out-of-range fields are dropped and counted (safety.watchdog.observation_problem says why).
"""

from __future__ import annotations

import math

from offboard.link.base import LinkStats
from offboard.safety.watchdog import observation_problem
from offboard.types import Observation, Vec3

REBOOT_JUMP_S = 5.0
ACCEL_MAX_M_S2 = 16 * 9.80665  # an IMU's usual full scale: anything beyond is not a reading


_isfinite = math.isfinite


def floats3(v, limit: float = math.inf) -> tuple[float, float, float] | None:
    """v (three numbers) as a float 3-tuple; None if it is not three finite numbers of magnitude
    up to limit. Per sample, so unpacked and checked without a generator."""
    try:
        a, b, c = v
        if _isfinite(a) and _isfinite(b) and _isfinite(c) and abs(a) <= limit and abs(b) <= limit and abs(c) <= limit:
            return (float(a), float(b), float(c))
    except (TypeError, ValueError):
        pass
    return None


def finite_time(t_s) -> bool:
    try:
        return _isfinite(t_s)
    except TypeError:
        return False


class SampleAssembler:
    """Pairs attitude, position/velocity and IMU on vehicle time; validates what it makes."""

    def __init__(self, stats: LinkStats, vel_max_age_s: float = 0.3, imu_max_age_s: float = 0.05):
        self.stats = stats
        self.vel_max_age_s = vel_max_age_s
        self.imu_max_age_s = imu_max_age_s
        self.last_drop_reason = ""
        # (t_s vehicle, vel NED m/s, pos NED m)
        self.posvel: tuple[float, Vec3, Vec3] | None = None
        self.imu: tuple[float, Vec3] | None = None        # (t_s vehicle, specific force FRD m/s^2)
        self.last_sample_t: float | None = None
        self.newest_t_s: float | None = None               # newest vehicle time seen in any sample

    def _saw(self, t_s: float) -> None:
        if self.newest_t_s is None or t_s > self.newest_t_s or t_s < self.newest_t_s - REBOOT_JUMP_S:
            self.newest_t_s = t_s

    def on_posvel(self, t_s: float, vel_ned_m_s: Vec3, pos_ned_m: Vec3) -> bool:
        """A position/velocity estimate (LOCAL_POSITION_NED); False (counted) if not finite."""
        vel, pos = floats3(vel_ned_m_s), floats3(pos_ned_m)
        if vel is None or pos is None or not finite_time(t_s):
            self.stats.samples_dropped += 1
            self.last_drop_reason = "non-finite position/velocity"
            return False
        self.posvel = (float(t_s), vel, pos)
        self._saw(t_s)
        return True

    def on_imu(self, t_s: float, accel_frd_m_s2: Vec3) -> bool:
        """An IMU specific-force sample; False if not finite or beyond ACCEL_MAX_M_S2."""
        acc = floats3(accel_frd_m_s2, ACCEL_MAX_M_S2)
        if acc is None or not finite_time(t_s):
            self.last_drop_reason = "IMU sample out of range"
            return False
        self.imu = (float(t_s), acc)
        self.stats.imu_samples += 1
        return True

    def attitude(self, t_s: float, q_wxyz, rate_frd_rad_s, now_s: float) -> Observation | None:
        """An attitude sample -> the Observation it completes, or None (no fresh estimate to
        pair with, a duplicate, or invalid: counted in stats.samples_dropped)."""
        v = self.posvel
        if v is None or not finite_time(t_s) or abs(t_s - v[0]) > self.vel_max_age_s:
            return None
        last = self.last_sample_t
        if last is not None and last - REBOOT_JUMP_S < t_s <= last:
            return None
        imu = self.imu
        acc = imu[1] if imu is not None and abs(imu[0] - t_s) <= self.imu_max_age_s else None
        try:
            obs = Observation(float(t_s), (float(q_wxyz[0]), float(q_wxyz[1]), float(q_wxyz[2]), float(q_wxyz[3])),
                              (float(rate_frd_rad_s[0]), float(rate_frd_rad_s[1]), float(rate_frd_rad_s[2])),
                              v[1], pos_ned_m=v[2], accel_frd_m_s2=acc, t_host_s=now_s)
        except (TypeError, ValueError, IndexError):
            obs = None
        problem = "malformed sample" if obs is None else observation_problem(obs)
        if problem is not None:
            self.stats.samples_dropped += 1
            self.last_drop_reason = problem
            return None
        self.last_sample_t = t_s
        self._saw(t_s)
        self.stats.samples += 1
        return obs
