"""`offboard sitl`: run the simulated vehicle standalone over MAVLink on loopback."""

from __future__ import annotations

import argparse
import math
import sys
import time

from sitl.harness.commands.ports import PortInUse, check_layout, port_number
from sitl.harness.commands.signing import add_signing_argument, load_signing_key, signing_kwargs

HELP = "run the simulated vehicle standalone over MAVLink on loopback"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    parser.add_argument("--port", type=port_number, default=None,
                        help="px4: the client's UDP port (default 14540, sent from 14580); "
                             "ardupilot: the TCP port served (default 5760)")
    parser.add_argument("--transport", choices=("udp", "tcp"), default=None,
                        help="override the flavour's layout (default: px4 udp, ardupilot tcp)")
    parser.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hover-error", type=float, default=0.0,
                        help="extra fractional error of the true hover throttle")
    add_signing_argument(parser, "unsigned or wrongly signed commands are ignored, as an autopilot "
                                 "with signing enabled does")
    parser.add_argument("--duration", type=_duration, default=0.0,
                        help="stop after this many wall seconds (0: until Ctrl-C)")


def _duration(text: str) -> float:
    """argparse type: seconds >= 0 (0 runs until Ctrl-C; negative would also run forever)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--duration must be seconds >= 0, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0.0):
        raise argparse.ArgumentTypeError(f"--duration must be >= 0 s (0: until Ctrl-C), got {text}")
    return v


def run(args: argparse.Namespace) -> int:
    from offboard.errors import ConfigError
    from sitl.server import SimVehicle, TcpServer, serve

    if not (args.speed > 0 and math.isfinite(args.speed)):
        raise ConfigError(f"--speed must be > 0, got {args.speed}")
    signing = signing_kwargs(load_signing_key(args.signing_key), SimVehicle, "SITL")
    # a client may already be waiting on the client port: only the server's own is refused
    # (PortInUse: exit 2, naming the port and its holder)
    for note in check_layout(args.autopilot, args.port, args.transport, client_too=False):
        print(f"offboard sitl: note: {note}", file=sys.stderr)
    try:
        srv = serve(args.autopilot, port=args.port, speed=args.speed, seed=args.seed,
                    transport=args.transport, hover_error=args.hover_error, **signing)
    except OSError as exc:  # taken between the check and the bind
        raise PortInUse(f"cannot open port {args.port or 'default'}: {exc.strerror}; choose another with --port") from None
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    if isinstance(srv, TcpServer):
        print(f"sitl {args.autopilot}: serving TCP 127.0.0.1:{srv.port} (clients: tcp:127.0.0.1:{srv.port}); "
              f"the clock starts with the first client", flush=True)
    else:
        print(f"sitl {args.autopilot}: sending from UDP 127.0.0.1:{srv.local_port} to "
              f"{srv.remote[0]}:{srv.remote[1]} (clients: udpin:127.0.0.1:{srv.remote[1]})", flush=True)
    from offboard.commands.common import STOP

    t0 = time.monotonic()
    try:
        # SIGTERM / SIGHUP are noted by the executable (STOP), not fatal: look at them here, or
        # a service manager's stop would wait for --duration (forever by default)
        while (args.duration <= 0 or time.monotonic() - t0 < args.duration) and not STOP.requested:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        srv.stop()
        sim = srv.sim
        print(f"sitl: stopped at t={sim.t_s:.1f} s, mode {sim.mode_name}, "
              f"{sim.rx_count} messages in, {sim.tx_count} out, {sim.rx_dropped} dropped", flush=True)
    return 0
