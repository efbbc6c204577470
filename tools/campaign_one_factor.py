"""One factor at a time: the default scenario (perfect camera, exact marker, calm, no latency)
with a single perturbation set to the edge of the campaign's range, flown by every controller.
Shows which single perturbation breaks which law (the campaign mixes them all).

    python tools/campaign_one_factor.py [--autopilot px4|ardupilot] [--goal metric|taught]
                                        [--estimate-errors none|position|recorded]
Prints a Markdown table: final true error (m) / peak tilt (deg), * = success.
"""

from __future__ import annotations

import argparse
import dataclasses

from sitl.harness.campaign_flight import fly
from sitl.harness.campaign_scenario import CONTROLLERS, nominal
from sitl.estimate_error import MODES
from sitl.options import SimOptions

CASES = {
    "none (default scenario)": {},
    "latency 40 ms": dict(latency_s=0.04), "latency 80 ms": dict(latency_s=0.08),
    "wind 3 m/s": dict(wind_ned_m_s=(3.0, 0.0, 0.0)), "gusts 0.8 m/s": dict(gust_std_m_s=0.8),
    "bearing noise 0.004 rad": dict(pixel_noise_rad=0.004), "focal +5 %": dict(focal_error=0.05),
    "mount 2 deg": dict(mount_error_rpy_deg=(1.5, 1.3, 2.0)), "marker x1.25": dict(marker_scale=1.25),
    "depth bounds x2": dict(depth_factor=2.0), "depth bounds x0.5": dict(depth_factor=0.5),
    "control 20 Hz": dict(control_rate_hz=20.0), "drop-outs 0.2/s x 0.5 s": dict(dropout_per_s=0.2, dropout_len_s=0.5),
    "start yaw 90 deg": dict(yaw_deg=90.0), "start offset 2 m": dict(start_n_m=2.0, start_e_m=0.0),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    ap.add_argument("--goal", choices=("metric", "taught"), default="metric")
    ap.add_argument("--estimate-errors", choices=MODES, default=SimOptions.estimate_errors,
                    help="how the SITL's estimate errs (sitl.estimate_error)")
    a = ap.parse_args()
    errs = "" if a.estimate_errors == SimOptions.estimate_errors else f", estimate errors {a.estimate_errors}"
    print(f"| perturbation ({a.autopilot}, {a.goal} goal{errs}) | " + " | ".join(CONTROLLERS) + " |")
    print("|---|" + "---|" * len(CONTROLLERS))
    for name, kw in CASES.items():
        scn = dataclasses.replace(nominal(autopilot=a.autopilot, goal=a.goal), **kw)
        cells = []
        for c in CONTROLLERS:
            r = fly(scn, c, estimate_errors=a.estimate_errors)
            cells.append(f"{r['final_error_m']:.3f} / {r['peak_tilt_deg']:.0f}{' *' if r['success'] else ''}")
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
