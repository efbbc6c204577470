"""Link latency and stream jitter over UDP loopback (medians, not a timed test).

latency: a fake vehicle thread sends ATTITUDE_QUATERNION + LOCAL_POSITION_NED at 100 Hz to our
PymavlinkLink (udpin); each telemetry sample goes through the link, the sample-triggered driver
step (watchdog, envelope; a fixed command stands in for the law so only the plumbing is timed)
and SET_ATTITUDE_TARGET back. Latency = send time of the sample -> receipt of the setpoint, on
one monotonic clock. jitter: a 250 Hz timer-driven stream; period error of the received setpoints.
--link mavsdk times MavsdkLink instead (MAVSDK's receive thread and callback hop included).
Usage: python tools/bench_link.py [--seconds 5] [--link pymavlink|mavsdk]
"""

from __future__ import annotations

import argparse
import socket
import statistics
import threading
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import open_transport
from offboard.types import Command


def pct(xs, p):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(p / 100 * len(xs)))]


def vehicle(port: int, seconds: float, hz: float, sent: dict, recv: list, stop: threading.Event):
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.0005)
    dst = ("127.0.0.1", port)
    t0 = time.monotonic()
    nxt = t0
    hb = 0.0
    while not stop.is_set() and time.monotonic() - t0 < seconds:
        now = time.monotonic()
        if now >= hb:
            hb = now + 0.1
            s.sendto(mav.heartbeat_encode(2, 12, 129, (6 << 16), 4).pack(mav), dst)
        if hz > 0 and now >= nxt:
            nxt += 1.0 / hz
            ms = int((now - t0) * 1000) + 1
            buf = mav.local_position_ned_encode(ms, 0, 0, -2, 0, 0, 0).pack(mav)
            buf += mav.attitude_quaternion_encode(ms, 1, 0, 0, 0, 0, 0, 0).pack(mav)
            sent[ms] = time.monotonic()
            s.sendto(buf, dst)
        try:
            data, _ = s.recvfrom(65535)
            recv.append((time.monotonic(), data))
        except socket.timeout:
            pass
    s.close()


def make_link(kind: str, port: int):
    if kind == "mavsdk":
        from offboard.link.mavsdk import MavsdkLink

        return MavsdkLink(f"udpin://127.0.0.1:{port}", use_imu=False)
    return PymavlinkLink(open_transport(f"udpin:127.0.0.1:{port}"))


def run(port: int, seconds: float, telemetry_hz: float, rate_hz: float, trigger: str, kind: str = "pymavlink"):
    link = make_link(kind, port)
    sent: dict = {}
    recv: list = []
    stop = threading.Event()
    th = threading.Thread(target=vehicle, args=(port, seconds, telemetry_hz, sent, recv, stop), daemon=True)
    th.start()
    cmd = Command(0.0, (0.1, 0.0, 0.0), 0.5)
    period = 1.0 / rate_hz
    t_end = time.monotonic() + seconds
    next_t = time.monotonic()
    stamps = {}  # setpoint time_boot_ms -> sample ms it answered
    last_sample = None
    while time.monotonic() < t_end:
        now = time.monotonic()
        link.wait_readable(max(0.0, next_t - now))
        now = time.monotonic()
        obs = link.poll(now)
        if obs:
            last_sample = obs[-1]
        if (trigger == "sample" and obs) or (trigger == "timer" and now >= next_t):
            link.service(now)
            link.send_setpoint(cmd, now)
            next_t = next_t + period if trigger == "timer" else now + period
        elif trigger == "sample" and now >= next_t:
            next_t = now + period
    stop.set()
    th.join()
    link.close()
    parser = mavlink.MAVLink(None)
    sp_times = []
    for t, data in recv:
        for m in parser.parse_buffer(data) or []:
            if m.get_type() == "SET_ATTITUDE_TARGET":
                sp_times.append(t)
    return sent, sp_times, last_sample


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--port", type=int, default=14701)
    ap.add_argument("--link", choices=("pymavlink", "mavsdk"), default="pymavlink")
    a = ap.parse_args()
    # latency: each sample answered at once; match each setpoint to the newest sample sent before it
    sent, sp, _ = run(a.port, a.seconds, 100.0, 100.0, "sample", a.link)
    sends = sorted(sent.values())
    lat = []
    import bisect
    for t in sp:
        i = bisect.bisect_right(sends, t) - 1
        if i >= 0:
            lat.append(t - sends[i])
    lat = lat[10:]
    print(f"link: {a.link}")
    print(f"latency sample->setpoint over UDP loopback: n={len(lat)} median {statistics.median(lat)*1e3:.3f} ms, "
          f"p99 {pct(lat, 99)*1e3:.3f} ms")
    _, sp, _ = run(a.port + 1, a.seconds, 0.0, 250.0, "timer", a.link)
    per = [b - a_ for a_, b in zip(sp, sp[1:])][5:]
    err = [abs(p - 1 / 250) for p in per]
    print(f"250 Hz stream: n={len(per)} mean period {statistics.mean(per)*1e3:.3f} ms, "
          f"period error median {statistics.median(err)*1e3:.3f} ms, p99 {pct(err, 99)*1e3:.3f} ms")


if __name__ == "__main__":
    main()
