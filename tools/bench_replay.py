"""Replay throughput (observations per second, median of runs) and recorder cost per record.

Usage: python tools/bench_replay.py [--seconds 60] [--runs 5]
Flies the synthetic closed loop (offboard/logs/synthetic.py) for --seconds of vehicle time at
100 Hz, then replays its own log and its .tlog (virtual camera). Target: >= 20,000 obs/s.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from offboard.config import load_config  # noqa: E402
from offboard.logs.features import VirtualCamera  # noqa: E402
from offboard.logs.recorder import FlightRecorder  # noqa: E402
from offboard.logs.replay import replay  # noqa: E402
from offboard.logs.sources import open_log  # noqa: E402
from offboard.logs.synthetic import synthetic_flight  # noqa: E402
from offboard.types import Command, ControllerStatus, Observation  # noqa: E402


def bench_recorder(tmp: Path, n: int = 20000) -> dict[str, float]:
    """Microseconds per record, flushed every record (the default)."""
    rec = FlightRecorder(tmp / "rec", load_config(None), {})
    o = Observation(12.345678901234567, (0.9987654321012345, 0.012345678901234, -0.0234567890123456, 0.0345678901234567),
                    (0.123456789012345, -0.23456789012345, 0.0345678901234567), (1.1234567890123, -2.234567890123, 0.3345678901234),
                    tuple((0.1234567890123456, -0.234567890123456, 0.9634567890123456) for _ in range(4)),
                    (1.0123456789012, 2.0123456789012, -3.0123456789012), (0.0123456789012, -0.0223456789012, -9.8123456789012))
    s = ControllerStatus(12.345678901234567, *(((0.1234567890123456, -0.234567890123456, 0.9634567890123456),) * 4),
                         1.2345678901234567, 9.812345678901234, 0.1234567890123456, (1.123456789012345, -2.23456789012345, 0.3456789012345),
                         0.5123456789012345, 0.5012345678901234, 19.61234567890123, 0, {})
    c = Command(12.345678901234567, (0.123456789012345, -0.23456789012345, 0.0345678901234567), 0.5123456789012345)
    pkt = bytes(range(44))
    out = {}
    for name, f, a in (("observation", rec.observation, o), ("status", rec.status, s), ("command", rec.command, c),
                       ("mavlink_in", lambda p: rec.mavlink_in(1.7e9, p), pkt)):
        t = time.perf_counter()
        for _ in range(n):
            f(a)
        out[name] = (time.perf_counter() - t) / n * 1e6
    rec.close({})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="vehicle time flown (s, 100 Hz)")
    ap.add_argument("--runs", type=int, default=5)
    a = ap.parse_args()
    cfg = load_config(None)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        t = time.perf_counter()
        summary = synthetic_flight(tmp / "f", cfg, duration_s=a.seconds, loss=None)
        print(f"flew {summary['ticks']} ticks in {time.perf_counter() - t:.2f} s (recording included)")
        for label, path, feats in (("own log", tmp / "f", None),
                                   ("tlog (virtual camera)", tmp / "f" / "mavlink.tlog",
                                    VirtualCamera(cfg, summary["target_ned_m"]))):
            rates, res = [], None
            for _ in range(a.runs):
                t = time.perf_counter()
                res = replay(open_log(path), cfg, feats)
                rates.append(res.samples / (time.perf_counter() - t))
            extra = f", {res.mismatches} mismatches of {res.commands_compared}" if res.commands_compared else ""
            print(f"{label:24s} {statistics.median(rates):10,.0f} obs/s  (median of {a.runs}; {res.samples} obs{extra})")
        for k, v in bench_recorder(tmp).items():
            print(f"recorder.{k:12s} {v:6.2f} us/record")
    return 0


if __name__ == "__main__":
    sys.exit(main())
