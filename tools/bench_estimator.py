"""Benchmark: one controller step with the estimators of offboard/control/ESTIMATOR.md
sections 3-4 on, as a ratio to the plain step, in the same process.

Run: python tools/bench_estimator.py [--repeat N] [--steps K]. Prints the median per tick of
N blocks of K steps (process CPU clock) for: the plain step (the autopilot's velocity, no
disturbance term, no engagement blend), + disturbance, + velocity "vision", + "fused", both,
and the shipped defaults; each as a ratio to the plain one.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from offboard.config import load_config  # noqa: E402
from offboard.control.controller import Controller  # noqa: E402
from offboard.types import Observation  # noqa: E402
from tools.bench import obs_for  # noqa: E402


def _obs(cfg, t: float) -> Observation:
    # bench.py's sample, with the specific force the velocity filter needs
    return dataclasses.replace(obs_for(cfg, t), accel_frd_m_s2=(0.1, -0.1, -9.8))


def _per_tick_us(cfg, repeat: int, steps: int) -> float:
    ctl = Controller(cfg, 0.5)
    obs = [_obs(cfg, 0.01 * k) for k in range(steps)]
    ctl.reset(obs[0])
    blocks = []
    for _ in range(repeat):
        ctl.reset(obs[0])
        t0 = time.process_time()
        for o in obs:
            ctl.step(o)
        blocks.append((time.process_time() - t0) / steps * 1e6)
    return statistics.median(blocks)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--steps", type=int, default=2000)
    a = ap.parse_args()
    # the plain step: the autopilot's velocity, no disturbance term, the goal at once
    base = load_config(autopilot="px4").replace(control={"engage_blend_s": 0.0})
    off = {"velocity": "autopilot", "disturbance": False}
    variants = {"plain": {}, "disturbance": {"disturbance": True}, "velocity vision": {"velocity": "vision"},
                "velocity fused": {"velocity": "fused"}, "both (fused)": {"disturbance": True, "velocity": "fused"},
                "defaults": None}
    plain = None
    for name, est in variants.items():
        cfg = load_config(autopilot="px4") if est is None else base.replace(estimator={**off, **est})
        us = _per_tick_us(cfg, a.repeat, a.steps)
        plain = plain or us
        print(f"{name:16s} {us:7.2f} us/tick  x{us / plain:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
