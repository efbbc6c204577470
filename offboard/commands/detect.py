"""`offboard detect IMAGE|FOLDER|VIDEO`: what the camera pipeline sees, for checking a setup.

Prints one line per frame (markers seen, target seen or why not) and, with --json, writes
{"frames": [{"file": ..., "markers": [{"id": N, "corners_px": [[u, v] x 4],
"bearings_frd": [[x, y, z] x 4]}], "target_bearings_frd": [[x, y, z] per point] | null,
"target_measured": [bool per point], "reason": ...}]} (corners in OpenCV's order, bearings
in the body frame through the configured mount). --annotate DIR writes the frames with the
detections drawn. Exit: 0 when the target was seen in some frame, 1 when in none, 2 when the
input or calibration cannot be used (a calibration of another image size included).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "show the markers and target bearings the camera pipeline sees in images"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from offboard.vision.settings import add_vision_arguments

    p.add_argument("input", help="an image, a folder of images, or a video file")
    add_vision_arguments(p)
    p.add_argument("--json", metavar="P", help="write the detections as JSON here ('-' for stdout)")
    p.add_argument("--annotate", metavar="DIR", help="write the frames with the detections drawn into DIR")


def _r(a, n=4):
    return [[round(float(x), n) for x in row] for row in a]


def run(args) -> int:
    from offboard.vision import draw
    from offboard.vision.detect import TargetLocator
    from offboard.vision.settings import build_camera, build_target, load_cfg, settings_from_args
    from offboard.vision.sources import open_frames

    cfg = load_cfg(args.config)
    s = settings_from_args(args)
    target = build_target(cfg, s)
    frames = open_frames(args.input)
    out_dir = Path(args.annotate) if args.annotate else None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    locator = None
    records = []
    seen = 0
    for f in frames:
        rec = {"file": f.source, "markers": [], "target_bearings_frd": None, "target_measured": None, "reason": ""}
        if f.image is None:
            rec["reason"] = "unreadable frame"
        else:
            if locator is None:
                h, w = f.image.shape[:2]
                cam = build_camera(cfg, s, (w, h), warn=lambda m: print(f"offboard detect: {m}", file=sys.stderr))
                locator = TargetLocator(cam, target)
            view = locator.locate(f.image)
            for mid in sorted(view.markers):
                c = view.markers[mid]
                rec["markers"].append({"id": int(mid), "corners_px": _r(c, 3), "bearings_frd": _r(locator.camera.bearings_body(c), 6)})
            if view.bearings_frd is not None:
                seen += 1
                rec["target_bearings_frd"] = _r(view.bearings_frd, 6)
                rec["target_measured"] = list(view.measured)
            rec["reason"] = view.reason
            if out_dir is not None:
                draw.annotate_to(out_dir / (Path(f.source).stem + ".png"), f.image, view, locator.camera)
        records.append(rec)
        ids = ",".join(str(m["id"]) for m in rec["markers"]) or "-"
        state = "target seen" if rec["target_bearings_frd"] is not None else f"target not seen ({rec['reason']})"
        print(f"{f.source}: markers {ids}; {state}")
    doc = {"frames": records}
    if args.json == "-":
        json.dump(doc, sys.stdout, indent=1)
        print()
    elif args.json:
        Path(args.json).write_text(json.dumps(doc, indent=1))
    print(f"target seen in {seen} of {len(records)} frame(s)", file=sys.stderr)
    return 0 if seen else 1
