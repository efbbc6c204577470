"""`offboard fly` against the ArduPilot SITL server from its boot, over TCP on 127.0.0.1, wall
clock: the SITL reports RC_CHANNELS as the real one does without a transmitter (throttle low),
so the hand-back must not go to LOITER; judged on the simulator's truth, sampled by this test
from the server's own vehicle for the whole watch after the hand-back."""

from __future__ import annotations

import json
import math
import threading
import time

import pytest

from offboard.cli import main
from sitl.harness.loopback import free_port

pytestmark = [pytest.mark.realtime, pytest.mark.slow]
EKF_BOOT_S = 12.0      # the flavour's boot proportions kept, shortened from its 40 s
WATCH_S = 10.0


def test_fly_from_boot_against_the_ardupilot_sitl_ends_holding_by_truth(tmp_path):
    from sitl.server import serve

    port = free_port("tcp")
    server = serve("ardupilot", port=port, start_pos_ned_m=(0.8, -0.5, 0.0), boot_position_delay_s=EKF_BOOT_S)
    sim = server.sim
    samples: list[tuple[float, str, tuple[float, float, float]]] = []
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            samples.append((sim.t_s, sim.mode_name, sim.truth.pos_ned_m))
            time.sleep(0.05)

    t = threading.Thread(target=sample, daemon=True)
    t.start()
    out = tmp_path / "fly.json"
    try:
        rc = main(["fly", "--connect", f"tcp:127.0.0.1:{port}", "--camera", "virtual", "--target-ned", "0,0,0",
                   "--takeoff", "3", "--duration", "25", "--json", str(out), "--log", str(tmp_path / "log")])
        end = time.monotonic() + WATCH_S   # the vehicle is the autopilot's now: keep watching it
        while time.monotonic() < end and samples and samples[-1][1] == "GUIDED" \
                and _last_other(samples) is not None and _guided_since(samples) < WATCH_S + 0.5:
            time.sleep(0.1)
    finally:
        stop.set()
        t.join(2.0)
        server.stop()
    s = json.loads(out.read_text())
    print({k: s.get(k) for k in ("outcome", "final_error_m", "handback_mode", "handback_plan", "hold_failed",
                                 "handback_drift_m", "handback_watch_s")})
    assert rc == 0 and s["outcome"] == "converged", s["message"]
    assert s["handback_mode"] == "GUIDED" and s["hold_failed"] == [] and "outside THR_DZ" in s["handback_plan"]
    # by truth: from the first sample in GUIDED after the servo's mode and BRAKE (the hand-back;
    # BRAKE can be shorter than the sampling period on a loaded machine), for the watch
    held = [(ts, p) for ts, mode, p in samples[_last_other(samples) + 1:] if mode == "GUIDED"]
    t0, p0 = held[0]
    assert held[-1][0] - t0 >= WATCH_S - 0.5
    assert max(math.dist(p, p0) for _, p in held) < 0.3


def _last_other(samples) -> int | None:
    """Index of the last sample in a mode other than GUIDED (the servo's GUIDED_NOGPS, BRAKE), or None."""
    return max((i for i, (_, m, _) in enumerate(samples) if m != "GUIDED"), default=None)


def _guided_since(samples) -> float:
    """Sim seconds in GUIDED since the last sample in another mode."""
    last = _last_other(samples)
    after = samples[last + 1:] if last is not None else []
    return after[-1][0] - after[0][0] if len(after) > 1 else 0.0
