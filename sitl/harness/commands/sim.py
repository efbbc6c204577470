"""`offboard sim`: fly the default mission on the built-in simulated vehicle.

The vehicle starts on the ground at (N, E) from the target centre (the NED origin), takes off
with the autopilot's own takeoff to -D, servos to the config's desired pose, hands back.
--link inprocess (default) runs in lockstep, far faster than real time; pymavlink and mavsdk
run in real time over loopback against the SITL's socket server, on the flavour's socket:
UDP for PX4 (from 14580 to 14540), TCP for ArduPilot (5760), like the real SITLs (`udp` is the
old, misleading name of `pymavlink`, still accepted). --link mavsdk --mavsdk-transport memory
runs the SITL in this process instead, in real time (MAVSDK's timers run on wall time: it
cannot run in lockstep, see offboard/link/mavsdk/). The mavsdk link uses MAVSDK's raw
connection over our transports, so its flight log holds the MAVLink traffic.

Gains that `offboard check-gains` rejects are refused (exit 2, with the checker's lines) unless
--force. `--json -` writes the summary to stdout (the human-readable lines then go to stderr).
Ports are checked before anything binds (sitl/harness/commands/ports.py). --controller ibvs|pbvs
flies a baseline through the same runtime (offboard/commands/law.py); its gains are not the
checker's subject; it flies with either camera, in lockstep or over a socket.

--camera points (default) projects the target points from the true pose (fast); --camera
images runs the whole camera pipeline on every frame: render (from the true pose, 640x480 90 deg
or --calibration's camera) -> detect -> bearings (latency compensated) -> law -> MAVLink, with
--frame-rate, --latency-ms and --pixel-noise (offboard/vision/rendered.py).
"""

from __future__ import annotations

import argparse
import sys

from offboard.commands import common as cs
from offboard.config import load_config
from offboard.errors import ConfigError
from offboard.commands.law import add_controller_argument, build_law, check_controller_args
from offboard.commands.handback import add_handback_argument, handback_params
from offboard.commands.reacquire import add_reacquire_arguments, reacquire_params
from offboard.commands.teach import add_teach_arguments, teach_params
from offboard.runtime.faults import parse_fault
from offboard.runtime.machine import MissionParams
from sitl.harness.lockstep import fly_lockstep
from sitl.harness.commands.ports import check_layout, port_number
from sitl.harness.commands.signing import add_signing_argument, load_signing_key
from sitl.estimate_error import MODES

HELP = "fly the default mission on the built-in simulated vehicle"
LINKS = ("inprocess", "pymavlink", "mavsdk", "udp")


def add_arguments(p: argparse.ArgumentParser) -> None:
    cs.add_common_arguments(p)
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    p.add_argument("--link", choices=LINKS, default="inprocess",
                   help="inprocess: lockstep, in memory (default); pymavlink: our link over the "
                        "flavour's loopback socket (PX4 UDP, ArduPilot TCP); mavsdk: the mavsdk "
                        "package over that socket; udp: deprecated name of pymavlink")
    p.add_argument("--start", default="1.5,-1.0,-3.0", metavar="N,E,D",
                   help="start on the ground at N,E (m from the target centre), take off to height -D")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hover-error", type=float, default=0.0, metavar="F",
                   help="true hover throttle differs from the reported parameter by this fraction")
    p.add_argument("--fault", action="append", default=[], metavar="KIND@T[:DUR]",
                   help="inject a fault T s after servo engagement (target-loss, telemetry-loss, "
                        "link-loss, pilot-takeover, nan-telemetry); repeatable")
    p.add_argument("--port", type=port_number, default=None, metavar="PORT",
                   help="loopback port for pymavlink/mavsdk, 1-65535 (default: the flavour's, 14540 or 5760)")
    p.add_argument("--ekf-boot", type=float, default=None, metavar="S",
                   help="ArduPilot flavour: sim seconds from boot until its EKF has a position "
                        "(default 40, as the real ArduCopter SITL; the mission waits for it)")
    p.add_argument("--estimate-errors", choices=MODES, default=None,
                   help="how the autopilot's estimate errs: recorded (position, velocity and heading as "
                        "the real SITLs' recordings, default), position (a position wander only), none")
    p.add_argument("--no-gps", dest="no_gps", action="store_true",
                   help="no GPS (ArduPilot: as ArduCopter with SIM_GPS1_ENABLE 0 and EKF3 on IMU, baro and "
                        "compass, no position messages; PX4: EKF2 without GNSS): the mission arms in the rate "
                        "mode and climbs on thrust with the baro height (docs/no-gps.md)")
    p.add_argument("--wind", type=cs.vec3_arg("--wind"), default=None, metavar="N,E,D",
                   help="steady wind of this flight (m/s, NED; default: the flavour's, calm)")
    p.add_argument("--gust", type=float, default=None, metavar="STD",
                   help="gusts of this flight: standard deviation of the gust process (m/s)")
    p.add_argument("--force", action="store_true",
                   help="fly gains that `offboard check-gains` rejects (default: refuse, exit 2)")
    add_signing_argument(p, "the link signs, the SITL verifies (--link pymavlink or mavsdk)")
    p.add_argument("--camera", choices=("points", "images"), default="points",
                   help="points: the target points projected from the true pose (default, fast); images: "
                        "render -> detect -> bearings on every frame")
    add_reacquire_arguments(p)
    add_handback_argument(p)
    add_controller_argument(p)
    add_teach_arguments(p, "take off to --start and hover")
    from offboard.commands.land import add_land_argument

    add_land_argument(p)
    from offboard.vision.rendered import add_images_arguments

    add_images_arguments(p)
    p.add_argument("--mavsdk-transport", choices=("loopback", "memory"), default="loopback",
                   help="--link mavsdk: loopback sockets to the SITL server (default), or memory: "
                        "the SITL in this process, driven in real time")


def refuse_bad_gains(cfg, force: bool) -> bool:
    """True when the gains fail the checker and the flight must not start (as `fly` does);
    the checker's failing lines go to stderr either way."""
    from offboard.control.gains import check_gains

    report = check_gains(cfg)
    if report.ok:
        return False
    fails = "\n".join(f"  {line}" for line in report.failures())
    if force:
        print(f"offboard sim: warning: flying gains that check-gains rejects (--force):\n{fails}", file=sys.stderr)
        return False
    print(f"offboard sim: the gains do not pass the gain checker (offboard check-gains):\n{fails}\n"
          f"refusing to fly; --force flies them anyway", file=sys.stderr)
    return True


def camera_factory(args, cfg, SimCamera):
    """truth() -> the flight's bearing source. points: the SimCamera's projection of the
    target points from truth (called with the truth sample; `cam(obs)` ignores obs); images:
    the camera pipeline on frames rendered from truth() (called with each Observation). The
    source built last is kept on the factory (`.last`) for the summary."""
    if args.camera == "points":
        sc = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad,
                       seed=args.seed)

        def make(truth):
            def bearings(_obs=None):
                tr = truth()
                return sc.observe(tr.pos_ned_m, tr.q_wxyz)
            return bearings
        return make
    from offboard.vision.render import RenderOptions
    from offboard.vision.rendered import images_options, rendered_camera
    import dataclasses

    opts = images_options(args, seed=args.seed)
    # a real sensor: a little noise and blur on the image itself
    opts = dataclasses.replace(opts, render=RenderOptions(noise_gray=4.0, blur_px=0.6, seed=args.seed + 1))
    rendered_camera(cfg, lambda: None, opts)  # a bad calibration file fails here, before any flight

    def make_images(truth):
        make_images.last = rendered_camera(cfg, truth, opts)
        return make_images.last
    make_images.last = None
    return make_images


def check_no_gps(args) -> None:
    """--no-gps flies the rate law: the baselines fly position or velocity targets (ArduPilot
    GUIDED, PX4 OFFBOARD position/velocity), which need a position."""
    if args.controller != "backstepping":
        raise ConfigError(f"--no-gps: --controller {args.controller} flies position targets in GUIDED, "
                          "which needs a position; fly the backstepping law")


def boot_kwargs(args) -> dict:
    """--ekf-boot, --estimate-errors, --no-gps, --wind and --gust as the SITL's keywords (nothing
    when not given: the flavour's own boot, estimate, GPS and weather)."""
    kw: dict = {}
    e = getattr(args, "estimate_errors", None)
    if e is not None:
        kw["estimate_errors"] = e
    if getattr(args, "no_gps", False):
        kw["gps"] = False
    b = getattr(args, "ekf_boot", None)
    if b is not None:
        if not (0.0 <= b <= 600.0):
            raise ConfigError(f"--ekf-boot must be within [0, 600] s, got {b:g}")
        kw["boot_position_delay_s"] = b
    wind = getattr(args, "wind", None)
    if wind is not None:
        if not all(abs(w) <= 30.0 for w in wind):
            raise ConfigError(f"--wind components must be within [-30, 30] m/s, got {wind}")
        kw["wind_ned_m_s"] = tuple(wind)
    gust = getattr(args, "gust", None)
    if gust is not None:
        if not (0.0 <= gust <= 20.0):
            raise ConfigError(f"--gust must be within [0, 20] m/s, got {gust:g}")
        kw["gust_std_m_s"] = gust
    return kw


def run(args) -> int:
    # the autopilot's preset (gains, inner-loop response) under the user's --config
    cfg = load_config(args.config, autopilot=args.autopilot)
    if args.link == "udp":
        print("offboard sim: note: --link udp is deprecated, it means --link pymavlink: the flavour's "
              "socket (UDP for PX4, TCP for ArduPilot)", file=sys.stderr)
        args.link = "pymavlink"
    n, e, d = cs.parse_vec3(args.start, "--start")
    if not d < -0.5:
        raise ConfigError(f"--start D must be below -0.5 m (a takeoff height), got {d:g}")
    if not (args.duration > 0):
        raise ConfigError("--duration must be > 0 s")
    if not -0.5 < args.hover_error < 0.5:
        raise ConfigError("--hover-error must be within (-0.5, 0.5)")
    if args.no_gps:
        check_no_gps(args)
    faults = [parse_fault(f) for f in args.fault]
    handback = handback_params(args, args.autopilot)   # a mode that cannot hold alone: exit 2
    check_controller_args(args)
    law = build_law(args, cfg)   # None: backstepping (whose gains the checker judges; a baseline has none)
    if law is None and refuse_bad_gains(cfg, args.force):
        return cs.EXIT_INPUT
    if args.land:
        from offboard.commands.land import refuse_bad_profile

        if law is not None:
            raise ConfigError("--land flies the backstepping law's descent: not with --controller ibvs|pbvs")
        if refuse_bad_profile(cfg, args.force, "offboard sim"):
            return cs.EXIT_INPUT
    memory = args.link == "mavsdk" and args.mavsdk_transport == "memory"
    if args.signing_key and (args.link == "inprocess" or memory):
        raise ConfigError("--signing-key signs what goes over a socket: use it with --link pymavlink "
                          "or --link mavsdk (over loopback), not the in-memory lockstep link")
    key = load_signing_key(args.signing_key)
    if args.link != "inprocess" and not memory:
        check_layout(args.autopilot, args.port)  # PortInUse (exit 2) names the port and its holder
    try:
        from sitl.camera import SimCamera
        from sitl.server import SimVehicle, serve
    except ImportError as exc:
        print(f"offboard sim: the built-in SITL is not available ({exc})", file=sys.stderr)
        return cs.EXIT_INPUT
    params = MissionParams(takeoff_alt_m=-d, servo_duration_s=args.duration, **reacquire_params(args), **handback,
                           **teach_params(args), land=args.land)
    cameras = camera_factory(args, cfg, SimCamera)
    meta = {"command": "sim", "autopilot": args.autopilot, "link": args.link, "start": [n, e, d],
            "seed": args.seed, "hover_error": args.hover_error, "faults": args.fault, "camera": args.camera,
            "controller": args.controller, **({"gps": False} if args.no_gps else {}),
            **({"land": True} if args.land else {})}
    out = cs.human_stream(args)
    rec = cs.open_recorder(args, cfg, meta)
    progress = cs.Progress(stream=out)
    start = (n, e, 0.0)
    if args.link == "inprocess":
        vehicle = SimVehicle(args.autopilot, seed=args.seed, start_pos_ned_m=start, hover_error=args.hover_error, **boot_kwargs(args))
        cam = cameras(lambda: vehicle.truth)
        # points: the projection from the true pose; images: the pipeline needs the observation
        # (telemetry attitude and times), not the truth
        source = {"bearings": lambda tr: cam(tr)} if args.camera == "points" else {"camera": cam}
        result = fly_lockstep(vehicle, cfg, params, autopilot=args.autopilot, faults=faults, law=law,
                              recorder=rec, progress=progress, max_time_s=args.duration + 120.0 + 60.0 * args.land, **source)
    else:
        from sitl.harness.commands import sim_realtime

        if memory:
            vehicle = SimVehicle(args.autopilot, seed=args.seed, start_pos_ned_m=start, hover_error=args.hover_error, **boot_kwargs(args))
            result = sim_realtime.run_mavsdk_memory(args, cfg, params, cameras, faults, rec, progress, vehicle, law=law)
        else:
            result = sim_realtime.run_realtime(args, cfg, params, cameras, faults, rec, progress, start, serve, key,
                                               law=law)
    progress.done()
    s = result.summary
    s["camera"] = args.camera
    if args.camera == "images":
        from offboard.vision.rendered import images_summary

        s["images"] = images_summary(getattr(cameras, "last", None))
    taught = None
    if args.teach:
        from offboard.commands.fly_images import write_taught

        taught = write_taught(args.teach, result.mission, cfg, s, f"sim --autopilot {args.autopilot} --start {args.start}")
    cs.print_summary(s, out)
    cs.write_json(args.json, s)
    cs.close_recorder(rec, result.mission, s, args)
    verdict = result.exit_status if taught is None else (0 if taught else 1)
    return cs.flight_exit_status(s.get("outcome"), verdict)
