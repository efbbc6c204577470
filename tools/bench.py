"""Benchmark of the core: one controller step (law + mapping + saturation) for 4 and 16
points, against a numpy version of the same law run in the same process; the rest of a tick's
pure checks (the sample check, the wire gate, the two metrics updates); and the ideal closed
loop's simulated seconds per wall second (1 kHz physics, 100 Hz control).

Run: python tools/bench.py [--repeat N]. Prints medians of N timing blocks (wall clock) and,
for the controller step, the fastest block on the process's CPU clock, which other load on a
shared machine disturbs far less.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from offboard.config import load_config  # noqa: E402
from offboard.control.controller import Controller  # noqa: E402
from offboard.runtime.report import Metrics  # noqa: E402
from offboard.safety.envelope import clamp_to_envelope  # noqa: E402
from offboard.safety.watchdog import observation_problem  # noqa: E402
from offboard.types import Observation  # noqa: E402
from sitl.harness.ideal import IdealLoop  # noqa: E402


def ring(n: int, radius: float = 0.7) -> tuple:
    return tuple((radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n), 0.0) for i in range(n))


def obs_for(cfg, t: float, pos=(1.5, -1.0, -3.0)) -> Observation:
    b = []
    for p in cfg.target.points_m:
        d = [p[i] - pos[i] for i in range(3)]
        n = math.sqrt(sum(x * x for x in d))
        b.append(tuple(x / n for x in d))
    q = (0.9998, 0.01, -0.015, 0.005)
    return Observation(t, q, (0.05, -0.02, 0.01), (0.3, -0.2, 0.05), tuple(b))


def numpy_step(cfg, R, rate, vel, bearings, w, sstar, u, ud):
    """The same law with numpy arrays: the baseline the plain-float version is measured against."""
    g = cfg.gains
    m, k1, k2, k3, k4 = cfg.vehicle.mass_kg, g.k1, g.k2, g.k3, g.k4
    e3 = np.array([0.0, 0.0, 1.0])
    Om, V = np.asarray(rate), R.T @ np.asarray(vel)
    d1 = (w[:, None] * bearings).sum(0) - R.T @ sstar
    d2 = m / k1 * V - d1
    F = -u * e3 + m * 9.80665 * R.T @ e3
    d3 = m / (k1 ** 2 * k2) * F + d2
    c4 = m ** 2 / (k1 ** 2 * k2 * (k1 * k2 + k3))
    d4 = c4 * (-ud * e3 - u * np.cross(Om, e3)) + d3
    G = (np.cross(Om, d3) - k1 * k2 / m * d3 - (k1 * k2 + k3 + k4) / m * d4) / c4
    h = G + ud * np.cross(Om, e3)
    return h[1] / u, -h[0] / u, -h[2]


def time_block(fn, n: int, clock=time.perf_counter) -> float:
    t = clock()
    for _ in range(n):
        fn()
    return (clock() - t) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    base = load_config()
    print(f"{'case':38s} {'median':>10s} {'vs numpy':>9s} {'min CPU':>10s}")
    for n in (4, 16):
        cfg = base if n == 4 else base.replace(target={"points_m": [list(p) for p in ring(n)]})
        ctl = Controller(cfg)
        o = obs_for(cfg, 0.0)
        ctl.reset(o)
        obs = [obs_for(cfg, 0.01 * (i + 1)) for i in range(2000)]
        it = iter(range(10 ** 9))

        def step():
            ctl.step(obs[next(it) % 2000])

        ours = statistics.median(time_block(step, 2000) for _ in range(args.repeat))
        cpu = min(time_block(step, 2000, time.process_time) for _ in range(2 * args.repeat))
        R = np.array([1.0, 0, 0, 0, 1, 0, 0, 0, 1]).reshape(3, 3)
        B = np.asarray(o.bearings_frd)
        w = np.asarray(cfg.weights)
        sstar = np.asarray(ctl.sstar_ned)
        base_t = statistics.median(time_block(lambda: numpy_step(cfg, R, o.rate_frd_rad_s, o.vel_ned_m_s, B, w, sstar, 9.8, 0.0), 2000)
                                   for _ in range(args.repeat))
        print(f"controller step, {n:2d} points (plain floats) {ours * 1e6:8.2f} us {ours / base_t:8.2f}x {cpu * 1e6:7.2f} us")
        print(f"numpy law only, {n:2d} points (baseline)      {base_t * 1e6:8.2f} us")
        if n == 4:
            cmds = [ctl.step(o)[0] for o in obs[:50]]
            truth, est = Metrics((0.0, 0.0, -2.0)), Metrics((0.0, 0.0, -2.0))
            pos = (1.5, -1.0, -3.0)

            def checks():
                k = next(it) % 50
                o = obs[k]
                observation_problem(o)
                clamp_to_envelope(cmds[k], o, cfg.limits, 0.5)
                truth.update(1.0, pos, o.q_wxyz, True)
                est.update(1.0, pos, o.q_wxyz, True)

            chk = statistics.median(time_block(checks, 2000) for _ in range(args.repeat))
            chk_cpu = min(time_block(checks, 2000, time.process_time) for _ in range(2 * args.repeat))
            print(f"tick checks (sample, gate, 2 metrics)     {chk * 1e6:8.2f} us {'':9s} {chk_cpu * 1e6:7.2f} us")
    rts = []
    for _ in range(max(3, args.repeat // 2)):
        loop = IdealLoop(base, model="rate", control_hz=100, physics_hz=1000)
        t = time.perf_counter()
        loop.run(10.0)
        rts.append(10.0 / (time.perf_counter() - t))
    print(f"ideal loop, 1 kHz physics + 100 Hz control: {statistics.median(rts):.1f}x real time (median of {len(rts)})")


if __name__ == "__main__":
    main()
