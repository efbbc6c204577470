"""Soak benchmark (not a test): N minutes of real-time servo over UDP loopback against the SITL
socket server, with telemetry jitter and packet loss both ways (offboard/link/faults.py
LossyTransport), through the pymavlink link and the runtime's real-time flight.

Reports: setpoint rate, latency percentiles (sample arrival -> setpoint on the wire, and the
telemetry's transport age above its minimum, i.e. jitter plus queueing), memory growth (RSS and
optionally tracemalloc's traced size, sampled once a minute) and the failsafes that fired.

    python tools/soak.py --minutes 10 [--autopilot px4] [--loss 0.01] [--jitter-ms 10]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from offboard.config import load_config  # noqa: E402
from offboard.link.faults import LossyTransport  # noqa: E402
from offboard.link.pymavlink_link import PymavlinkLink  # noqa: E402
from offboard.link.transport import open_transport  # noqa: E402
from offboard.runtime.flight import fly_realtime  # noqa: E402
from offboard.runtime.machine import MissionParams  # noqa: E402
from sitl.harness.loopback import free_port  # noqa: E402


def rss_mb() -> float:
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def pct(xs: list[float], p: float) -> float:
    if not xs:
        return float("nan")
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(p / 100.0 * (len(s) - 1))))]


class Probe:
    """The link, watched: latency of each setpoint after the sample it answers, telemetry age."""

    def __init__(self, link, clock):
        self._link, self._clock = link, clock
        self.last_obs_host = None
        self.sp_latency_ms: list[float] = []
        self.age: list[float] = []
        self.memory: list[tuple[float, float, float]] = []  # (t, RSS MB, traced MB)
        self._next_mem = 0.0

    def __getattr__(self, name):
        return getattr(self._link, name)

    def poll(self, now_s):
        obs = self._link.poll(now_s)
        for o in obs:
            self.age.append(o.t_host_s - o.t_s)
            self.last_obs_host = o.t_host_s
        if now_s >= self._next_mem:
            self._next_mem = now_s + 60.0
            self.memory.append((now_s, rss_mb(), (tracemalloc.get_traced_memory()[0] / 1e6) if tracemalloc.is_tracing() else None))
        return obs

    def send_setpoint(self, cmd, now_s):
        ok = self._link.send_setpoint(cmd, now_s)
        if ok and self.last_obs_host is not None:
            self.sp_latency_ms.append((self._clock() - self.last_obs_host) * 1e3)
        return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    ap.add_argument("--loss", type=float, default=0.01, help="packet loss probability, each way")
    ap.add_argument("--jitter-ms", type=float, default=10.0, help="telemetry delay jitter, uniform 0..J ms")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="write the report as JSON here")
    ap.add_argument("--tracemalloc", action="store_true",
                    help="also trace Python allocations (slows the loop several-fold: not for rate figures)")
    args = ap.parse_args(argv)

    from sitl.camera import SimCamera  # the harness side: only this tool wires product and SITL
    from sitl.server import serve

    clock = time.monotonic
    cfg = load_config(None, autopilot=args.autopilot)
    servo_s = args.minutes * 60.0
    params = MissionParams(takeoff_alt_m=3.0, servo_duration_s=servo_s)
    cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad,
                    seed=args.seed)
    port = free_port()
    # UDP for both autopilots (the loss model is per datagram)
    server = serve(args.autopilot, port=port, seed=args.seed, start_pos_ned_m=(1.5, -1.0, 0.0), transport="udp")
    sim = server.sim
    if args.tracemalloc:
        tracemalloc.start(1)
    tr = LossyTransport(open_transport(f"udpin:127.0.0.1:{port}"), clock, args.loss, args.jitter_ms / 1e3, args.seed)
    probe = Probe(PymavlinkLink(tr, vel_max_age_s=cfg.safety.telemetry_timeout_s), clock)

    def truth():
        with server.lock:
            t = sim.truth
        return t.pos_ned_m, t.q_wxyz

    def bearings(_obs):
        with server.lock:
            t = sim.truth
        return cam.observe(t.pos_ned_m, t.q_wxyz)

    t0 = clock()
    try:
        # confirm_s beyond the run: servo the whole time instead of handing back at the goal
        res = fly_realtime(probe, cfg, params, autopilot=args.autopilot, bearings=bearings, truth=truth,
                           link_name="udp", confirm_s=servo_s + 60.0, max_time_s=servo_s + 60.0,
                           crashed=lambda: bool(sim.crashed))
    finally:
        wall = clock() - t0
        probe.close()
        server.stop()
    s = res.summary
    age = probe.age
    age_min = min(age) if age else 0.0
    jit_ms = [(a - age_min) * 1e3 for a in age]
    mem = probe.memory
    report = {
        "minutes": args.minutes, "autopilot": args.autopilot, "loss": args.loss, "jitter_ms": args.jitter_ms,
        "outcome": s.get("outcome"), "final_error_m": s.get("final_error_m"), "wall_s": round(wall, 1),
        "servo_time_s": s.get("servo_time_s"), "setpoints_sent": s.get("setpoints_sent"),
        "setpoint_rate_hz": s.get("setpoint_rate_hz"),
        "latency_ms": {p: round(pct(probe.sp_latency_ms, p), 3) for p in (50, 95, 99, 99.9)} |
                      {"max": round(max(probe.sp_latency_ms, default=float("nan")), 3)},
        "telemetry_age_above_min_ms": {p: round(pct(jit_ms, p), 2) for p in (50, 95, 99)} |
                                      {"max": round(max(jit_ms, default=float("nan")), 2)},
        "lost_in": tr.lost_in, "lost_out": tr.lost_out, "samples": s.get("samples"),
        "samples_dropped": s.get("samples_dropped"), "rx_bad": s.get("rx_bad"),
        "memory": [{"t_min": round((t - mem[0][0]) / 60.0, 1), "rss_mb": round(r, 1),
                    "traced_mb": round(m, 2) if m is not None else None} for t, r, m in mem],
        "rss_growth_mb": round(mem[-1][1] - mem[0][1], 1) if len(mem) > 1 else None,
        "traced_growth_mb": round(mem[-1][2] - mem[0][2], 2) if len(mem) > 1 and mem[0][2] is not None else None,
        "failsafes": s.get("failsafes"),
    }
    text = json.dumps(report, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
