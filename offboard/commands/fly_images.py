"""`offboard fly --camera images` and `--teach`: the camera pipeline against an external SITL,
and writing what was taught.

--camera images renders the pad at --target-ned from the autopilot's ground truth (link.truth:
PX4 SITL HIL_STATE_QUATERNION, ArduPilot SITL SIM_STATE, in local NED), then
detects, turns the corners into bearings (latency compensated) and flies the law on them. A
real autopilot sends no truth: before anything flies, `images_camera` waits for it (the
truth needs a position estimate to be placed in local NED: ArduPilot's EKF takes a while after
boot) and refuses when it does not come.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from offboard.commands import common as cs

TRUTH_AFTER_POSITION_S = 3.0   # truth must come this soon after the first position estimate (s)
TRUTH_MAX_AGE_S = 0.5          # older truth renders nothing (a stalled SITL is a stopped camera)


def wait_for_truth(link, rate_hz: float, ready_timeout_s: float) -> bool:
    """Ask for the telemetry (truth included) and poll until link.truth comes (True), or a
    position estimate has flowed TRUTH_AFTER_POSITION_S without truth, or ready_timeout_s
    passed (False). Wall clock: this runs before the flight, on the command's own clock."""
    if not hasattr(link, "truth"):
        return False
    t0 = now = time.monotonic()
    request = getattr(link, "request_telemetry", None)
    if request is not None:
        request(rate_hz, now)
    position_since = None
    while True:
        now = time.monotonic()
        for o in link.poll(now):
            if position_since is None and o.pos_ned_m is not None:
                position_since = now
        link.service(now)
        if link.truth is not None:
            return True
        if position_since is not None and now - position_since > TRUTH_AFTER_POSITION_S:
            return False
        if now - t0 > ready_timeout_s:
            return False
        cs.check_not_stopped("while waiting for the simulator's ground truth")
        waiter = getattr(link, "wait_readable", None)
        waiter(0.02) if waiter else time.sleep(0.02)


def images_camera(args, cfg, link, target_ned_m):
    """The bearing source of --camera images (offboard.vision.rendered), or None after saying
    why on stderr when the autopilot sends no ground truth (the caller exits 2)."""
    from offboard.vision.rendered import images_options, rendered_camera

    opts = images_options(args)
    rendered_camera(cfg, lambda: None, opts)  # a bad --calibration fails here (ConfigError, exit 2)
    print("offboard fly: --camera images: waiting for the simulator's ground truth "
          "(HIL_STATE_QUATERNION / SIM_STATE)", file=sys.stderr)
    if not wait_for_truth(link, cfg.control.rate_hz, args.ready_timeout):
        print(f"offboard fly: --camera images renders from the simulator's ground truth, and the autopilot on "
              f"{args.connect} sends none (no HIL_STATE_QUATERNION / SIM_STATE: a real vehicle, or a SITL "
              f"without it); refusing to fly. Use --camera virtual --pose-source anchored on a real vehicle",
              file=sys.stderr)
        return None

    def truth():
        tr = link.truth
        if tr is None or tr.t_host_s is None or time.monotonic() - tr.t_host_s > TRUTH_MAX_AGE_S:
            return None
        return tr

    return rendered_camera(cfg, truth, opts, target_ned_m=tuple(target_ned_m))


def write_taught(path: str, mission, cfg, summary: dict, source: str) -> bool:
    """Teach from the mission's recorded samples (MissionParams.teach_s) and write the
    [desired] fragment to path; summary gets taught_position_m / taught_samples. False (said
    on stderr) when nothing was recorded."""
    from offboard.vision.teach import fragment, teach

    samples = list(getattr(mission, "taught", []) or [])
    if not samples:
        print(f"offboard: nothing taught: the target was not seen after the ready phase ({mission.message})",
              file=sys.stderr)
        summary["taught_position_m"], summary["taught_samples"] = None, 0
        return False
    taught = teach(samples, cfg.target.points_m)
    Path(path).write_text(fragment(taught, source))
    summary["taught_position_m"] = [round(float(c), 4) for c in taught.position_m]
    summary["taught_samples"] = taught.samples
    summary["taught_t_s"] = [round(samples[0].t_s, 3), round(samples[-1].t_s, 3)]
    print(f"wrote {path}: desired position {', '.join(f'{x:.3f}' for x in taught.position_m)} m "
          f"from {taught.samples} sample(s)", file=sys.stderr)
    return True
