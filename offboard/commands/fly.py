"""`offboard fly`: the same mission against a real or external SITL autopilot over MAVLink.

The autopilot is recognised from its HEARTBEAT (--autopilot auto, the default) and its preset
applied under --config; the config must pass the gain checker. The mission refuses to servo
unless the vehicle is identified and ready (up to --ready-timeout) and telemetry flows.
--camera virtual synthesises bearings of a target at --target-ned from a camera pose chosen by
--pose-source (offboard/runtime/camera_pose.py: the simulator's truth when the autopilot
sends it, else the velocity anchored to the position estimate over --anchor-tau seconds);
the flight is judged by truth whenever it comes (JSON position_source). --camera images runs
the whole camera pipeline against an external SITL: frames rendered from the autopilot's ground
truth (HIL_STATE_QUATERNION / SIM_STATE, link.truth) -> detect -> bearings -> law; an autopilot
that sends no truth is refused (exit 2). --teach OUT.toml teaches by showing instead of
servoing: after the ready phase (and --takeoff) the bearings seen with the attitude of that
moment become the [desired] fragment; nothing is sent. SIGTERM and SIGHUP hand back like
Ctrl-C (the runner's handlers). --controller ibvs|pbvs flies a baseline instead of the
backstepping law through the same mission, failsafes, link and log (offboard/commands/law.py):
position / velocity targets in PX4 OFFBOARD / ArduPilot GUIDED, handed back holding position.
Exit status as in offboard/cli.py: 3 when no autopilot answers or it refuses.
"""

from __future__ import annotations

import argparse
import inspect
import re
import sys
import time

from offboard.commands import common as cs
from offboard.runtime.camera_pose import POSE_SOURCES as SOURCES
from offboard.config import load_config
from offboard.errors import ConfigError, LinkError

HELP = "fly against a real or external SITL autopilot over MAVLink"
# what the autopilots' rate loops cost, for the refusal below: the sysid sweeps behind the
# presets (offboard/presets/*.toml, offboard/control/DERIVATION.md)
PX4_LOOP_DELAY_NOTE = "PX4's rate loop acts like a ~95 ms delay (sysid sweeps), ArduCopter's ~45 ms"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect", required=True, metavar="URL",
                   help="udpin:0.0.0.0:14540 | udpout:HOST:PORT | tcp:HOST:5760 | /dev/ttyACM0,921600 "
                        "(serial needs pyserial)")
    cs.add_common_arguments(p)
    p.add_argument("--takeoff", type=float, default=None, metavar="H",
                   help="arm and take off to H m with the autopilot's own takeoff (default: already flying)")
    p.add_argument("--camera", choices=("virtual", "images"), default=None,
                   help="virtual: bearings of a target at --target-ned seen from --pose-source; images: "
                        "frames rendered from the SITL's ground truth -> detect -> bearings")
    p.add_argument("--target-ned", type=cs.vec3_arg("--target-ned"), default=None, metavar="N,E,D",
                   help="target centre in the autopilot's local NED frame (m); negative values as typed")
    p.add_argument("--pose-source", choices=SOURCES, default=None,
                   help="camera pose for --camera virtual: truth (the simulator's), estimate (the "
                        "autopilot's), anchored (velocity pulled to the estimate); default: truth "
                        "whenever the autopilot sends it, else anchored")
    p.add_argument("--link", choices=("pymavlink", "mavsdk"), default="pymavlink")
    p.add_argument("--autopilot", choices=("auto", "px4", "ardupilot"), default="auto",
                   help="whose preset to start from before --config (default auto: from the HEARTBEAT)")
    p.add_argument("--target-system", type=int, default=None, metavar="ID",
                   help="only obey the autopilot with this MAVLink system id (1-255); others are refused")
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key (32 raw bytes or 64 hex characters)")
    p.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="give up when no autopilot heartbeat came within this (s, default 5)")
    p.add_argument("--ready-timeout", type=float, default=90.0, metavar="S",
                   help="wait this long for the vehicle to be ready: EKF origin and position, GPS, "
                        "pre-arm (s, default 90; ArduCopter's EKF needs ~40 s after boot)")
    from offboard.commands.law import add_controller_argument
    from offboard.commands.handback import add_handback_argument
    from offboard.commands.reacquire import add_reacquire_arguments
    from offboard.commands.teach import add_teach_arguments

    add_teach_arguments(p, "at the pose after the ready phase (and --takeoff)")
    from offboard.vision.rendered import add_images_arguments

    add_controller_argument(p)
    add_reacquire_arguments(p)
    add_handback_argument(p)
    add_images_arguments(p)
    from offboard.commands.land import add_land_argument

    add_land_argument(p)
    p.add_argument("--anchor-tau", type=float, default=30.0, metavar="S",
                   help="--pose-source anchored: its position follows the velocity and is pulled to "
                        "the position estimate with this time constant (s, default 30)")


def _check_args(args) -> None:
    cs.check_connect_url(args.connect)
    if args.camera not in ("virtual", "images"):
        raise ConfigError("no camera source: this build flies with --camera virtual or --camera images "
                          "and --target-ned N,E,D (a live camera is not wired into `fly` yet)")
    if args.target_ned is None:
        raise ConfigError(f"--camera {args.camera} needs --target-ned N,E,D")
    if args.camera == "images" and args.pose_source not in (None, "truth"):
        raise ConfigError("--camera images renders from the SITL's ground truth: --pose-source must be truth")
    from offboard.commands.law import check_controller_args
    from offboard.commands.reacquire import reacquire_params
    from offboard.commands.teach import teach_params
    from offboard.vision.rendered import images_options

    teach_params(args)
    check_controller_args(args)
    reacquire_params(args)   # bad values: exit 2 before anything connects
    from offboard.commands.handback import handback_params

    handback_params(args, None if args.autopilot == "auto" else args.autopilot)
    if args.camera == "images":
        images_options(args)
    if args.takeoff is not None and not 0.5 <= args.takeoff <= 50.0:
        raise ConfigError("--takeoff must be between 0.5 and 50 m")
    for name in ("connect_timeout", "ready_timeout", "anchor_tau"):
        cs.positive("--" + name.replace("_", "-"), getattr(args, name))
    if args.target_system is not None and not 1 <= args.target_system <= 255:
        raise ConfigError(f"--target-system must be a MAVLink system id 1-255, got {args.target_system}")


def _link_options(cls, **wanted) -> dict:
    """The constructor options this build's link class takes; an option the user asked for
    that it does not take is a ConfigError (never silently ignored)."""
    params = inspect.signature(cls).parameters
    out = {}
    for key, (value, flag) in wanted.items():
        if value is None:
            continue
        if key not in params:
            raise ConfigError(f"{flag} is not supported by the {cls.__name__} of this build")
        out[key] = value
    return out


def _open_link(args, vel_max_age_s: float):
    key = None
    if args.signing_key:
        try:
            from offboard.link.signing import load_key
        except ImportError:
            raise ConfigError("--signing-key: MAVLink signing is not available in this build") from None
        key = load_key(args.signing_key)
    if args.link == "mavsdk":
        from offboard.link.mavsdk import MavsdkLink as Link

        try:  # MAVSDK's raw connection over our transport: the recorder gets the bytes
            conn = cs.open_link_transport(args.connect)
        except (LinkError, ConfigError):
            if "://" not in args.connect:
                raise
            conn = args.connect  # a MAVSDK-only URL (tcpin://, ...): MAVSDK's own socket, no raw bytes
            print(f"offboard fly: {args.connect} is opened by MAVSDK itself: mavlink.tlog stays empty",
                  file=sys.stderr)
    else:
        from offboard.link.pymavlink_link import PymavlinkLink as Link

        conn = cs.open_link_transport(args.connect)
    opts = _link_options(Link, signing_key=(key, "--signing-key"))
    if args.target_system is not None:
        opts["expected_sysid"] = args.target_system  # the link refuses every other system
    # not forced on the link: the HEARTBEAT names the autopilot and _fly checks --autopilot against it
    return Link(conn, vel_max_age_s=vel_max_age_s, **opts)


def _identify(link, timeout_s: float, url: str) -> str:
    """Poll until the link has identified an autopilot from its HEARTBEAT; its dialect name."""
    t_end = time.monotonic() + timeout_s
    while True:
        now = time.monotonic()
        link.poll(now)
        if link.info is not None:
            dialect = getattr(link, "dialect", None)
            return dialect.name if dialect is not None else link.info.autopilot
        cs.check_not_stopped("while waiting for the heartbeat")
        if now >= t_end:
            warn = "; ".join(getattr(link, "warnings", []) or [])
            raise LinkError(f"no autopilot heartbeat on {url} within {timeout_s:g} s"
                            + (f" ({warn})" if warn else "") + ": is it running, is the URL right?")
        waiter = getattr(link, "wait_readable", None)
        waiter(0.05) if waiter else time.sleep(0.05)


def run(args) -> int:
    from offboard.commands.law import build_law

    _check_args(args)
    out = cs.human_stream(args)
    # the link's own staleness rule needs the config's telemetry timeout: defaults first
    base = load_config(args.config, autopilot=None if args.autopilot == "auto" else args.autopilot)
    build_law(args, base)  # a baseline that cannot run: exit 2, nothing opened
    link = _open_link(args, base.safety.telemetry_timeout_s)
    try:
        return _fly(args, link, out)
    finally:
        link.close()


def _fly(args, link, out) -> int:
    from offboard.control.gains import check_gains
    from offboard.runtime.camera_pose import CameraPose
    from offboard.runtime.flight import fly_realtime

    t0 = time.monotonic()
    try:
        autopilot = _identify(link, args.connect_timeout, args.connect)
    except LinkError as exc:  # the JSON a script waits for, even when nothing answered
        why = str(exc)
        seen = [w for w in getattr(link, "warnings", []) if w]
        if seen:  # e.g. an autopilot that is not --target-system: say what was on the wire
            why += "; " + "; ".join(seen)
        s = {"outcome": "aborted:no-heartbeat", "message": why, "autopilot": None, "link": args.link,
             "setpoints_sent": 0, "wall_time_s": round(time.monotonic() - t0, 3), "log_dir": None}
        print(f"outcome: {s['outcome']}", file=out)
        print(f"offboard fly: {why}", file=sys.stderr)
        cs.write_json(args.json, s)
        return cs.EXIT_LINK
    if args.target_system is not None and link.info.system_id != args.target_system:
        raise LinkError(f"the autopilot on {args.connect} is system {link.info.system_id}, not "
                        f"--target-system {args.target_system}: refusing to fly it")
    if args.autopilot not in ("auto", autopilot):
        raise ConfigError(f"--autopilot {args.autopilot}, but the vehicle's HEARTBEAT says {autopilot}: "
                          f"drop --autopilot (auto) or connect to the right vehicle")
    if args.pose_source == "truth" and not hasattr(link, "truth"):
        raise ConfigError(f"--pose-source truth: the {type(link).__name__} of this build does not receive the "
                          "simulator's ground truth; use --pose-source anchored or estimate")
    cfg = load_config(args.config, autopilot=autopilot)
    print(f"offboard fly: {autopilot} (system {link.info.system_id}) on {args.connect}: its preset, "
          f"then {args.config or 'no --config'}", file=sys.stderr)
    from offboard.commands.law import build_law, is_baseline

    law = build_law(args, cfg)   # the identified autopilot's preset under --config
    report = check_gains(cfg)
    if not report.ok and not is_baseline(args):   # the gains are the backstepping law's
        print(report.text(), file=sys.stderr)
        print(f"offboard fly: the config does not pass the gain checker; refusing to fly ({PX4_LOOP_DELAY_NOTE})",
              file=sys.stderr)
        return 2
    if getattr(args, "land", False):
        from offboard.commands.land import refuse_bad_profile

        if is_baseline(args):
            raise ConfigError("--land flies the backstepping law's descent: not with --controller ibvs|pbvs")
        if refuse_bad_profile(cfg, False, "offboard fly"):
            return 2
    target = args.target_ned
    points = [tuple(t + p for t, p in zip(target, pt)) for pt in cfg.target.points_m]
    goal = tuple(t + d for t, d in zip(target, cfg.desired.position_m))
    images = None
    if args.camera == "images":  # before anything is recorded: refused (exit 2) without ground truth
        from offboard.commands.fly_images import images_camera

        images = images_camera(args, cfg, link, target)
        if images is None:
            return cs.EXIT_INPUT
    cs.check_not_stopped("before the flight")  # from here on the runner's handlers hand back
    rec = cs.open_recorder(args, cfg, {"command": "fly", "connect": args.connect, "autopilot": autopilot,
                                       "target_ned_m": list(target), "pose_source": args.pose_source,
                                       "controller": args.controller})
    if rec is not None and hasattr(link, "on_rx"):
        link.on_rx, link.on_tx = rec.mavlink_in, rec.mavlink_out
    camera = CameraPose(link, points, cfg.camera.fov_deg, cfg.camera.mount_rpy_deg, source=args.pose_source,
                        anchor_tau_s=args.anchor_tau)
    bearings, truth, label = camera.bearings, camera.judge, camera.label
    if images is not None:
        bearings, truth, label = images, (lambda: link.truth), "sim-truth"
    from offboard.commands.handback import handback_params
    from offboard.commands.reacquire import reacquire_params
    from offboard.commands.teach import teach_params
    from offboard.runtime.machine import MissionParams

    params = MissionParams(takeoff_alt_m=args.takeoff, servo_duration_s=args.duration,
                           connect_timeout_s=args.connect_timeout, ready_timeout_s=args.ready_timeout,
                           **teach_params(args), **reacquire_params(args), **handback_params(args, autopilot),
                           land=bool(getattr(args, "land", False)))
    progress = cs.Progress(stream=out)
    shown = {"key": None}

    def on_wait(text: str) -> None:
        """The ready phase says what the vehicle still lacks: a live line on a terminal, else
        one line per new reason (counts in it do not make a new line)."""
        key = re.sub(r"[\d.]+", "#", text)
        if key == shown["key"] and sys.stderr.isatty():  # rewrite the line above in place
            sys.stderr.write(f"\033[F\033[Koffboard fly: {text}\n")
            sys.stderr.flush()
        elif key != shown["key"]:
            print(f"offboard fly: {text}", file=sys.stderr)
        shown["key"] = key

    result = fly_realtime(link, cfg, params, autopilot=autopilot, bearings=bearings, truth=truth,
                          truth_label=label, recorder=rec, on_wait=on_wait, law=law, goal_ned_m=goal, link_name=args.link, progress=progress,
                          max_time_s=args.duration + args.ready_timeout + (args.takeoff is not None) * 90.0 + 30.0
                          + params.land * 60.0)
    progress.done()
    s = result.summary
    s["camera"] = args.camera
    if images is not None:
        from offboard.vision.rendered import images_summary

        s["images"] = images_summary(images)
    taught = None
    if args.teach:
        from offboard.commands.fly_images import write_taught

        taught = write_taught(args.teach, result.mission, cfg, s, f"fly --connect {args.connect}")
    s["autopilot"] = autopilot
    s.setdefault("position_source", camera.label())
    s["pose_source"] = args.pose_source or "auto"
    s.setdefault("log_dir", str(rec.path) if rec is not None else None)
    cs.print_summary(s, out)
    if args.pose_source == "truth" and getattr(link, "truth", None) is None:
        print("offboard fly: no ground truth came (only simulators send HIL_STATE_QUATERNION / SIM_STATE), so "
              "the virtual camera saw nothing: use --pose-source anchored or estimate on a real vehicle",
              file=sys.stderr)
    cs.close_recorder(rec, result.mission, s, args)
    cs.write_json(args.json, s)
    verdict = result.exit_status if taught is None else (0 if taught else 1)
    return cs.flight_exit_status(s.get("outcome"), verdict)
