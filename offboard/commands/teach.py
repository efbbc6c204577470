"""`offboard teach`: teach by showing. Hover where the controller should bring the camera,
then teach: the bearings seen there, rotated by the attitude of the same moment, become the
desired inertial bearings p*_i (the law holds them fixed in NED). Written as a TOML fragment
of the [desired] section (position_m, which today's config understands, and bearings_ned).

Sources: --log LOG (an offboard log folder or flight.jsonl: the observations with bearings in
the last --window seconds, or up to --at T), or --image F --attitude R,P,Y (deg) with the
camera pipeline (a frame saved at the pose, e.g. rendered by the simulator). --sim N,E,D (the
simulator takes off at N,E to -D, hovers, and the camera pipeline on its rendered frames is
taught there) is the simulator harness's: sitl/harness/commands/teach.py runs this command with
it; a live vehicle: `offboard fly --teach`.
Exit 2: bad input, no sample that saw the target.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

HELP = "store the bearings seen at the current pose as the desired ones (TOML fragment)"


def add_teach_arguments(p: argparse.ArgumentParser, where: str) -> None:
    """--teach OUT.toml / --teach-window S on a flight command (fly, sim); `where` says where
    that command teaches (after which phase, at which pose)."""
    p.add_argument("--teach", metavar="OUT.toml",
                   help=f"teach by showing: {where}, record the bearings seen there with the attitude of that "
                        "moment and write the [desired] fragment here; no servo")
    p.add_argument("--teach-window", type=float, default=1.0, metavar="S",
                   help="--teach: average this many seconds of samples (default 1)")


def teach_params(args) -> dict:
    """MissionParams keyword arguments of --teach / --teach-window (ConfigError on a bad window)."""
    from offboard.errors import ConfigError

    if args.teach and not 0 < args.teach_window <= 10.0:
        raise ConfigError("--teach-window must be within (0, 10] s")
    return {"teach_s": args.teach_window if args.teach else None}


def add_arguments(p: argparse.ArgumentParser) -> None:
    from offboard.vision.settings import add_vision_arguments

    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--log", metavar="LOG", help="an offboard flight log (folder or flight.jsonl)")
    src.add_argument("--image", metavar="F", help="a camera frame taken at the pose (needs --attitude)")
    src.add_argument("--sim", metavar="N,E,D", help="hover the simulator at N,E,D (m from the target centre) and "
                                                    "teach what its rendered camera sees there (needs the simulator "
                                                    "harness)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4", help="--sim: the flavour (default px4)")
    p.add_argument("--attitude", metavar="R,P,Y", help="attitude of the vehicle for --image (roll, pitch, yaw deg)")
    p.add_argument("--at", type=float, metavar="T", help="--log: teach at vehicle time T s (default: the end)")
    p.add_argument("--window", type=float, default=1.0, metavar="S", help="--log: average over this many seconds (default 1)")
    p.add_argument("-o", "--output", metavar="F", help="write the fragment here (default: stdout)")
    p.add_argument("--position-only", action="store_true", help="omit bearings_ned (for configs without that key)")
    add_vision_arguments(p)


def _from_log(args, cfg):
    from offboard.errors import ConfigError, LogError
    from offboard.logs.reader import OwnLog

    try:
        log = OwnLog(args.log)
    except LogError as exc:
        raise ConfigError(str(exc)) from None
    obs = [o for k, o in log.events() if k == "o" and o.bearings_frd is not None]
    if args.at is not None:
        obs = [o for o in obs if o.t_s <= args.at]
    if not obs:
        raise ConfigError(f"{args.log}: no observation with bearings" + (f" up to t = {args.at} s" if args.at is not None else ""))
    t_end = obs[-1].t_s
    return [o for o in obs if o.t_s >= t_end - args.window], f"log {args.log}"


def _from_image(args, cfg):
    from types import SimpleNamespace

    from offboard.commands.common import parse_vec3
    from offboard.errors import ConfigError
    from offboard.frames import euler_to_quat
    from offboard.vision.detect import TargetLocator
    from offboard.vision.settings import build_camera, build_target, settings_from_args
    from offboard.vision.sources import read_image

    if not args.attitude:
        raise ConfigError("--image needs --attitude R,P,Y (deg): the attitude when the frame was taken")
    r, p, y = (math.radians(a) for a in parse_vec3(args.attitude, "--attitude"))
    img = read_image(args.image)
    if img is None:
        raise ConfigError(f"{args.image}: not a readable image")
    s = settings_from_args(args)
    cam = build_camera(cfg, s, (img.shape[1], img.shape[0]), warn=lambda m: print(f"offboard teach: {m}", file=sys.stderr))
    view = TargetLocator(cam, build_target(cfg, s)).locate(img)
    if view.bearings_frd is None:
        raise ConfigError(f"{args.image}: target not seen ({view.reason})")
    return [SimpleNamespace(t_s=None, q_wxyz=euler_to_quat(r, p, y), bearings_frd=view.bearings_frd)], f"image {args.image}"


SIM_COMMAND = "offboard sim --camera images --start N,E,D --teach OUT.toml"


def run(args) -> int:
    if args.sim:
        # the simulator is not part of the product: its harness provides `teach --sim` (an
        # `offboard.commands` entry point that wraps this command); without it, say what to run
        from offboard.errors import ConfigError

        raise ConfigError(f"--sim is the simulator harness's (sitl.harness: its `teach` entry point), and no "
                          f"harness is registered; `{SIM_COMMAND}` teaches on the simulator the same way")
    from offboard.vision.settings import load_cfg
    from offboard.vision.teach import fragment, teach

    cfg = load_cfg(args.config)
    samples, source = _from_log(args, cfg) if args.log else _from_image(args, cfg)
    taught = teach(samples, cfg.target.points_m)
    text = fragment(taught, source, bearings=not args.position_only)
    if args.output:
        Path(args.output).write_text(text)
        print(f"wrote {args.output}: desired position {', '.join(f'{x:.3f}' for x in taught.position_m)} m "
              f"from {taught.samples} sample(s)", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
