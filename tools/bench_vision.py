"""Vision speed: detection + bearings per 640x480 frame vs OpenCV's ArUco detector alone,
renderer frame rate, and the lockstep flight on rendered images vs real time.

    python tools/bench_vision.py [--frames 60] [--no-flight] [--json PATH]

Frames are rendered from poses over the servo's range (1.6-3.2 m, +-0.15 rad tilt, any yaw)
with sensor noise and blur. "OpenCV alone" is cv2.aruco.ArucoDetector(dictionary,
DetectorParameters()).detectMarkers on the same gray frames; "pipeline" is what a frame costs
in the whole frame: detection with sub-pixel corners, undistortion, the diagonal centres, the
partial-visibility rule and the body bearings. Medians over 3 x the frames, the two timed
alternately on each frame (a load change on the shared machine then hits both alike).
"In flight": ImageBearings on consecutive frames of a smooth path, searching the window
around where the target was (the whole frame when that does not find every marker).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from offboard.frames import euler_to_quat  # noqa: E402
from offboard.vision.camera import default_camera  # noqa: E402
from offboard.vision.detect import MarkerTarget, TargetLocator, dictionary_by_name  # noqa: E402
from offboard.vision.render import RenderOptions, target_renderer  # noqa: E402


def _poses(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [((rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), -rng.uniform(1.6, 3.2)),
             euler_to_quat(rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15), rng.uniform(-3, 3))) for _ in range(n)]


def _median_ms(fn, items, repeat: int = 3) -> float:
    times = []
    for it in items:
        best = float("inf")
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn(it)
            best = min(best, time.perf_counter() - t0)
        times.append(best)
    return 1e3 * statistics.median(times)


def bench_detection(n_frames: int) -> dict:
    cam = default_camera()
    target = MarkerTarget()
    r = target_renderer(cam, target, options=RenderOptions(noise_gray=4.0, blur_px=0.6))
    frames = [r.render(p, q) for p, q in _poses(n_frames)]
    alone = cv2.aruco.ArucoDetector(dictionary_by_name(target.dictionary), cv2.aruco.DetectorParameters())
    loc = TargetLocator(cam, target)
    lost = sum(loc.locate(f).bearings_frd is None for f in frames)
    # interleaved per frame, so a load change on the machine hits both the same
    ta, tp = [], []
    for _ in range(3):
        for f in frames:
            t0 = time.perf_counter()
            alone.detectMarkers(f)
            t1 = time.perf_counter()
            loc.locate(f)
            tp.append(time.perf_counter() - t1)
            ta.append(t1 - t0)
    t_alone, t_pipe = 1e3 * statistics.median(ta), 1e3 * statistics.median(tp)
    # a flight: consecutive frames along a smooth path, the pipeline as ImageBearings runs it
    from offboard.vision.pipeline import ImageBearings

    seq = [r.render((0.8 - 0.02 * k, -0.5 + 0.015 * k, -2.6 + 0.01 * k), euler_to_quat(0.05, -0.04, 0.3 + 0.01 * k))
           for k in range(n_frames)]
    ib = ImageBearings(cam, target)
    ts = []
    for f in seq:
        t0 = time.perf_counter()
        ib.locate(f)
        ts.append(time.perf_counter() - t0)
    t_track = 1e3 * statistics.median(ts)
    return {"frames": n_frames, "lost": lost, "tracked_ms": round(t_track, 3), "tracked_ratio": round(t_track / t_alone, 3),
            "full_searches": ib.full_searches, "opencv_alone_ms": round(t_alone, 3), "pipeline_ms": round(t_pipe, 3),
            "ratio": round(t_pipe / t_alone, 3), "threads": cv2.getNumThreads()}


def bench_render(n_frames: int) -> dict:
    out = {}
    cam = default_camera()
    for name, opt in (("plain", RenderOptions()), ("noise+blur", RenderOptions(noise_gray=4.0, blur_px=0.6)),
                      ("noise+blur+motion", RenderOptions(noise_gray=4.0, blur_px=0.6, exposure_s=0.01))):
        r = target_renderer(cam, MarkerTarget(), options=opt)
        poses = _poses(n_frames, 1)
        ms = _median_ms(lambda pq: r.render(pq[0], pq[1], (0.8, -0.5, 0.3)), poses, repeat=1)
        out[name] = {"render_ms": round(ms, 3), "fps": round(1e3 / ms, 1)}
    return out


def bench_flight(autopilot: str) -> dict:
    from offboard.config import load_config
    from sitl.harness.render_loop import fly_on_images

    cfg = load_config(autopilot=autopilot)
    f = fly_on_images(cfg, autopilot, options=RenderOptions(noise_gray=4.0, blur_px=0.6), corner_noise_px=1.0)
    return {"autopilot": autopilot, "outcome": f.outcome, "final_error_m": round(f.final_error_m or -1, 4),
            "sim_time_s": round(f.sim_time_s, 2), "wall_time_s": round(f.wall_time_s, 2),
            "real_time_factor": round(f.sim_time_s / f.wall_time_s, 2), "frames": f.frames_rendered}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--no-flight", action="store_true")
    ap.add_argument("--json", metavar="PATH")
    a = ap.parse_args(argv)
    res = {"detection": bench_detection(a.frames), "render": bench_render(a.frames)}
    d = res["detection"]
    print(f"detection+bearings {d['pipeline_ms']:.2f} ms/frame, OpenCV ArUco alone {d['opencv_alone_ms']:.2f} ms "
          f"(ratio {d['ratio']:.2f}, target <= 1.5), lost {d['lost']}/{d['frames']}")
    print(f"  in flight (tracking window, consecutive frames) {d['tracked_ms']:.2f} ms/frame "
          f"(ratio {d['tracked_ratio']:.2f}; {d['full_searches']} whole-frame searches in {d['frames']})")
    for k, v in res["render"].items():
        print(f"render {k:18s} {v['render_ms']:6.2f} ms  {v['fps']:6.1f} fps (need 30)")
    if not a.no_flight:
        res["flight"] = [bench_flight(x) for x in ("px4", "ardupilot")]
        for f in res["flight"]:
            print(f"lockstep on images {f['autopilot']:9s} {f['outcome']} {f['final_error_m']:.3f} m: "
                  f"{f['sim_time_s']:.1f} s simulated in {f['wall_time_s']:.1f} s ({f['real_time_factor']:.2f}x real time)")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2))
    ok = d["ratio"] <= 1.5 and all(v["fps"] >= 30 for v in res["render"].values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
