"""`offboard fly`: the same mission against a real or external SITL autopilot over MAVLink.

Refuses to start unless the config passes the gain checker; the mission itself refuses to
servo unless the vehicle is identified and telemetry flows (aborted:no-heartbeat /
aborted:no-telemetry). --camera virtual synthesises bearings from the autopilot's attitude and
a position that follows its velocity, anchored to its position estimate over --anchor-tau
seconds (offboard/runtime/anchored.py: the estimate alone wanders and the servo chased it),
and a target at --target-ned; the JSON then reports that position in place of the truth.
"""

from __future__ import annotations

import argparse
import sys

from offboard.config import load_config
from offboard.errors import ConfigError
from offboard.commands.args import parse_vec3
from offboard.runtime import cli_support as cs
from offboard.runtime.flight import fly_realtime
from offboard.runtime.machine import MissionParams


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect", required=True, metavar="URL",
                   help="udpin:0.0.0.0:14540 | udpout:HOST:PORT | tcp:HOST:5760 | /dev/ttyACM0,921600")
    cs.add_common_arguments(p)
    p.add_argument("--takeoff", type=float, default=None, metavar="H",
                   help="arm and take off to H m with the autopilot's own takeoff (default: already flying)")
    p.add_argument("--camera", choices=("virtual",), default=None,
                   help="virtual: bearings from the autopilot's estimate and --target-ned")
    p.add_argument("--target-ned", default=None, metavar="N,E,D", help="target centre in the autopilot's local NED frame (m)")
    p.add_argument("--link", choices=("pymavlink", "mavsdk"), default="pymavlink")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default=None,
                   help="start from that autopilot's preset (gains tuned to its rate loop) before --config")
    p.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="give up when no autopilot heartbeat came within this (s, default 5)")
    p.add_argument("--anchor-tau", type=float, default=30.0, metavar="S",
                   help="virtual camera: its position follows the velocity and is pulled to the "
                        "position estimate with this time constant (s, default 30)")


def run(args) -> int:
    cfg = load_config(args.config, autopilot=args.autopilot)
    if args.camera != "virtual":
        raise ConfigError("no camera source: this build flies with --camera virtual --target-ned N,E,D "
                          "(a real detector is not wired into `fly` yet)")
    if args.target_ned is None:
        raise ConfigError("--camera virtual needs --target-ned N,E,D")
    target = parse_vec3(args.target_ned, "--target-ned")
    if args.takeoff is not None and not 0.5 <= args.takeoff <= 50.0:
        raise ConfigError("--takeoff must be between 0.5 and 50 m")
    from offboard.control.gains import check_gains

    report = check_gains(cfg)
    if not report.ok:
        print(report.text(), file=sys.stderr)
        print("offboard fly: the config does not pass the gain checker; refusing to fly", file=sys.stderr)
        return 2
    if args.autopilot is None:
        print("offboard fly: no --autopilot: flying the generic defaults, not a preset tuned to the "
              "autopilot's rate loop (PX4's is ~3x slower than the paper's gains assume)", file=sys.stderr)
    if not (args.connect_timeout > 0):
        raise ConfigError("--connect-timeout must be > 0 s")
    if not (args.anchor_tau > 0):
        raise ConfigError("--anchor-tau must be > 0 s")
    from offboard.runtime.anchored import AnchoredPosition
    from offboard.vision.virtual import virtual_bearings

    points = [tuple(t + p for t, p in zip(target, pt)) for pt in cfg.target.points_m]
    goal = tuple(t + d for t, d in zip(target, cfg.desired.position_m))
    if args.link == "mavsdk":
        from offboard.errors import LinkError
        from offboard.link.mavsdk_link import MavsdkLink
        from offboard.link.transport import open_transport

        # MAVSDK's raw connection over our transport: the recorder (attached below) gets the bytes
        try:
            conn = open_transport(args.connect)
        except LinkError:
            if "://" not in args.connect:
                raise
            conn = args.connect  # a MAVSDK-only URL (tcpin://, ...): MAVSDK's own socket, no raw bytes
            print(f"offboard fly: {args.connect} is opened by MAVSDK itself: mavlink.tlog stays empty",
                  file=sys.stderr)
        link = MavsdkLink(conn, vel_max_age_s=cfg.safety.telemetry_timeout_s)
    else:
        from offboard.link.pymavlink_link import PymavlinkLink
        from offboard.link.transport import open_transport

        link = PymavlinkLink(open_transport(args.connect), vel_max_age_s=cfg.safety.telemetry_timeout_s)
    rec = cs.open_recorder(args, cfg, {"command": "fly", "connect": args.connect, "target_ned": list(target)})
    if rec is not None and hasattr(link, "on_rx"):
        link.on_rx, link.on_tx = rec.mavlink_in, rec.mavlink_out
    last = {"obs": None, "pos": None}
    cam_pos = AnchoredPosition(args.anchor_tau)

    def bearings(obs):
        last["obs"], last["pos"] = obs, cam_pos.update(obs)
        return virtual_bearings(points, last["pos"], obs.q_wxyz, cfg.camera.fov_deg, cfg.camera.mount_rpy_deg)

    def truth():
        o, p = last["obs"], last["pos"]
        return None if o is None or p is None else (p, o.q_wxyz)

    params = MissionParams(takeoff_alt_m=args.takeoff, servo_duration_s=args.duration,
                           connect_timeout_s=args.connect_timeout)
    progress = cs.Progress()
    try:
        result = fly_realtime(link, cfg, params, autopilot=None, bearings=bearings, truth=truth, recorder=rec,
                              goal_ned_m=goal, link_name=args.link, progress=progress,
                              max_time_s=args.duration + (args.takeoff is not None) * 90.0 + 30.0)
    finally:
        link.close()
    progress.done()
    s = result.summary
    s["autopilot"] = link.info.autopilot if link.info else None
    s["position_source"] = f"autopilot velocity anchored to its estimate (tau {args.anchor_tau:g} s)"
    cs.print_summary(s)
    cs.write_json(args.json, s)
    cs.close_recorder(rec, result.mission, s, args)
    return result.exit_status
