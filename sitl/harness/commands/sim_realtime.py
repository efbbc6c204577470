"""The real-time flights of `offboard sim`: our pymavlink link or MAVSDK over the flavour's
loopback socket to the SITL's socket server, or MAVSDK against the SITL in this process
(--mavsdk-transport memory). Wall clock: these are the `realtime` tier.
"""

from __future__ import annotations

import time

from offboard.runtime.flight import fly_realtime
from sitl.harness.lockstep import fault_injector


def run_realtime(args, cfg, params, cameras, faults, rec, progress, start, serve, key: bytes | None = None,
                 law=None):
    """Our link or MAVSDK over loopback to the SITL's socket server; key: MAVLink signing on both
    ends; law: a baseline (None: the backstepping controller).
    cameras(truth) -> the bearing source (sim.camera_factory), rendered from the truth under the lock."""
    from offboard.link.pymavlink_link import PymavlinkLink
    from offboard.commands.common import open_link_transport
    from sitl.harness.commands.signing import signing_kwargs
    from sitl.harness.commands.sim import boot_kwargs
    from sitl.server import SimVehicle

    ap = args.autopilot
    # PX4 over UDP, ArduPilot over TCP (its SITL's serial0), for both links
    server = serve(ap, port=args.port, seed=args.seed, start_pos_ned_m=start, hover_error=args.hover_error,
                   **boot_kwargs(args),
                   **signing_kwargs(key, SimVehicle, "SITL"))
    sim = server.sim
    try:
        url = f"udpin:127.0.0.1:{args.port or 14540}" if ap == "px4" else f"tcp:127.0.0.1:{args.port or 5760}"
        if args.link == "pymavlink":
            cls, what = PymavlinkLink, "pymavlink link"
        else:
            from offboard.link.mavsdk import MavsdkLink

            cls, what = MavsdkLink, "MAVSDK link"  # MAVSDK's raw connection: the recorder gets every packet
        link = cls(open_link_transport(url), vel_max_age_s=cfg.safety.telemetry_timeout_s,
                   on_rx=rec and rec.mavlink_in, on_tx=rec and rec.mavlink_out, **signing_kwargs(key, cls, what))

        def truth_sample():
            with server.lock:
                return sim.truth

        def truth():
            tr = truth_sample()
            return tr.pos_ned_m, tr.q_wxyz

        bearings = cameras(truth_sample)

        def pilot(mode):
            with server.lock:
                sim.pilot_set_mode(mode)

        t0 = time.monotonic()
        result = fly_realtime(link, cfg, params, autopilot=ap, bearings=bearings, truth=truth, recorder=rec,
                              link_name=args.link, progress=progress,
                              faults=fault_injector(faults, ap, pilot_set_mode=pilot), crashed=lambda: bool(sim.crashed),
                              max_time_s=args.duration + 60.0, linger_s=2.0, law=law)
        result.summary["sim_time_s"] = round(sim.t_s, 3)
        result.summary["wall_time_s"] = round(time.monotonic() - t0, 3)
        link.close()
        return result
    finally:
        server.stop()


def run_mavsdk_memory(args, cfg, params, cameras, faults, rec, progress, sim, law=None):
    """--link mavsdk --mavsdk-transport memory: MAVSDK (raw connection) against the SITL in
    this process over a PacedTransport, in real time. The vehicle is advanced on this thread
    (inside the link's poll / wait), so truth, pilot and crash checks need no lock."""
    from offboard.link.mavsdk import MavsdkLink
    from offboard.link.transport import PacedTransport

    link = MavsdkLink(PacedTransport(sim), vel_max_age_s=cfg.safety.telemetry_timeout_s,
                      on_rx=rec and rec.mavlink_in, on_tx=rec and rec.mavlink_out)
    try:
        t0 = time.monotonic()
        result = fly_realtime(link, cfg, params, autopilot=args.autopilot,
                              bearings=cameras(lambda: sim.truth),
                              truth=lambda: (sim.truth.pos_ned_m, sim.truth.q_wxyz), recorder=rec,
                              link_name="mavsdk", progress=progress,
                              faults=fault_injector(faults, args.autopilot, pilot_set_mode=sim.pilot_set_mode),
                              crashed=lambda: bool(sim.crashed),
                              max_time_s=args.duration + 60.0, linger_s=2.0, law=law)
        result.summary["sim_time_s"] = round(sim.t_s, 3)
        result.summary["wall_time_s"] = round(time.monotonic() - t0, 3)
        result.summary["mavsdk_transport"] = "memory"
        return result
    finally:
        link.close()
