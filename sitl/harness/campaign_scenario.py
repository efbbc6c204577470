"""Campaign scenarios: one seeded draw of every perturbation, and the camera that applies them.

A scenario depends only on (campaign seed, index), never on the order or the worker that flies
it, so results are identical whatever the worker count. Frames: NED (the pad centre is the
origin, on the ground), FRD body; m, s, rad unless a name says deg.
"""

from __future__ import annotations

import math
import random
from dataclasses import asdict, dataclass

from offboard.types import Quat, Vec3
from sitl.camera import SimCamera

CONTROLLERS = ("backstepping", "ibvs", "pbvs")
GOALS = ("taught", "metric")

# the perturbations the report bins results by: field -> (label, unit)
PERTURBATIONS = {
    "start_offset_m": ("start offset", "m"),
    "yaw_deg": ("start yaw", "deg"),
    "wind_m_s": ("wind", "m/s"),
    "gust_std_m_s": ("gusts (1 sigma)", "m/s"),
    "pixel_noise_rad": ("bearing noise", "rad"),
    "focal_error": ("focal-length error", "-"),
    "mount_error_deg": ("camera mount error", "deg"),
    "marker_scale": ("marker size factor (model/true)", "-"),
    "depth_factor": ("depth bounds factor", "-"),
    "latency_s": ("telemetry latency", "s"),
    "dropout_per_s": ("telemetry drop-outs", "1/s"),
    "control_rate_hz": ("control rate", "Hz"),
}


@dataclass(frozen=True)
class Scenario:
    """One draw. start_*: where the vehicle takes off to (NED, relative to the pad centre);
    goal: how the goal is stated (taught bearings or a metric height over the pad)."""

    index: int
    seed: int
    autopilot: str
    goal: str
    start_n_m: float
    start_e_m: float
    start_height_m: float
    yaw_deg: float
    wind_ned_m_s: Vec3
    gust_std_m_s: float
    pixel_noise_rad: float
    focal_error: float
    mount_error_rpy_deg: Vec3
    marker_scale: float
    depth_factor: float
    latency_s: float
    dropout_per_s: float
    dropout_len_s: float
    control_rate_hz: float

    @property
    def start_offset_m(self) -> float:
        return math.hypot(self.start_n_m, self.start_e_m)

    @property
    def wind_m_s(self) -> float:
        return math.hypot(self.wind_ned_m_s[0], self.wind_ned_m_s[1])

    @property
    def mount_error_deg(self) -> float:
        return math.sqrt(sum(a * a for a in self.mount_error_rpy_deg))

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in PERTURBATIONS:
            d[k] = getattr(self, k)
        return d


def nominal(index: int = 0, autopilot: str = "px4", goal: str = "metric", seed: int = 0) -> Scenario:
    """The default scenario with a perfect camera and an exact marker size (the one where every
    controller must converge): 1.5 m off, 1 m above the goal, calm air, no latency."""
    return Scenario(index, seed, autopilot, goal, 1.2, -0.9, 3.0, 0.0, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                    (0.0, 0.0, 0.0), 1.0, 1.0, 0.0, 0.0, 0.0, 100.0)


def sample(campaign_seed: int, index: int, autopilots: tuple[str, ...] = ("px4",)) -> Scenario:
    """Scenario `index` of the campaign `campaign_seed` (independent of every other index)."""
    r = random.Random(campaign_seed * 1_000_003 + index * 7919 + 17)
    lat = r.uniform(0.3, 2.0)
    a = r.uniform(-math.pi, math.pi)
    w = r.uniform(0.0, 3.0)
    wd = r.uniform(-math.pi, math.pi)
    tilt_err = r.uniform(0.0, 2.0)
    te_dir = r.uniform(-math.pi, math.pi)
    return Scenario(
        index=index, seed=r.randrange(1 << 30), autopilot=autopilots[index % len(autopilots)],
        goal=GOALS[(index // len(autopilots)) % 2],
        start_n_m=lat * math.cos(a), start_e_m=lat * math.sin(a), start_height_m=r.uniform(1.6, 3.5),
        yaw_deg=r.uniform(-90.0, 90.0),
        wind_ned_m_s=(w * math.cos(wd), w * math.sin(wd), 0.0), gust_std_m_s=r.uniform(0.0, 0.8),
        pixel_noise_rad=r.uniform(0.0, 0.004), focal_error=r.uniform(-0.05, 0.05),
        mount_error_rpy_deg=(tilt_err * math.cos(te_dir), tilt_err * math.sin(te_dir), r.uniform(-2.0, 2.0)),
        marker_scale=math.exp(r.uniform(math.log(0.8), math.log(1.25))),
        depth_factor=math.exp(r.uniform(math.log(0.5), math.log(2.0))),
        latency_s=r.uniform(0.0, 0.08), dropout_per_s=r.uniform(0.0, 0.2), dropout_len_s=r.uniform(0.1, 0.5),
        control_rate_hz=r.choice((20.0, 30.0, 50.0, 100.0)))


class PerturbedCamera:
    """The true camera: the pad's true corners seen through a mount rotated by the scenario's
    mount error, a focal-length error (normalised coordinates scaled by 1 + focal_error) and
    seeded bearing noise. The controllers assume a perfect camera (zero mount, exact focal)."""

    def __init__(self, points_ned_m, fov_deg: float, scn: Scenario, noise: bool = True):
        self.cam = SimCamera(points_ned_m, scn.mount_error_rpy_deg, fov_deg,
                             scn.pixel_noise_rad if noise else 0.0, seed=scn.seed + 1)
        R = self.cam.R_bc
        self._R_bc = R
        self._k = 1.0 + scn.focal_error

    def observe(self, pos_ned_m: Vec3, q_wxyz: Quat) -> tuple[Vec3, ...] | None:
        """Body-frame bearings as the (miscalibrated) camera reports them, or None."""
        b = self.cam.observe(pos_ned_m, q_wxyz)
        if b is None:
            return None
        R, k = self._R_bc, self._k
        out = []
        for v in b:
            # into the camera frame (what the sensor measures), scale the image, read as body
            cx = R[0] * v[0] + R[3] * v[1] + R[6] * v[2]
            cy = R[1] * v[0] + R[4] * v[1] + R[7] * v[2]
            cz = R[2] * v[0] + R[5] * v[1] + R[8] * v[2]
            cx, cy = cx * k, cy * k
            n = math.sqrt(cx * cx + cy * cy + cz * cz)
            out.append((cx / n, cy / n, cz / n))
        return tuple(out)
