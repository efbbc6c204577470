"""Real-time loopback serving: pymavlink and the mavsdk package attach unchanged.

Each test runs the stub in a thread on non-default ports and stops by itself (timeouts
everywhere). Real time: a few seconds each.
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from sitl.server import SimVehicle, TcpServer, UdpServer
from sitl.harness.loopback import free_port

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


def _ack(m, command: int, timeout: float = 3.0) -> int | None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if a is not None and a.command == command:
            return a.result
    return None


def _cmd(m, command: int, *p: float) -> int | None:
    pp = list(p) + [0.0] * (7 - len(p))
    m.mav.command_long_send(1, 1, command, 0, *pp)
    return _ack(m, command)


# durations below are on the vehicle's clock (sim.t_s), which is what the physics checks
# depend on; the wall clock only bounds a server that stopped advancing
WALL_LIMIT_S = 60.0


def _wait(sim: SimVehicle, cond, vehicle_s: float) -> bool:
    """Poll cond until it holds, for at most vehicle_s of the vehicle's time."""
    t_end, wall_end = sim.t_s + vehicle_s, time.monotonic() + WALL_LIMIT_S
    while sim.t_s < t_end and time.monotonic() < wall_end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def _stream(m, sim: SimVehicle, secs: float, thrust: float, rates=(0.0, 0.0, 0.0), hz: float = 50.0) -> None:
    """Rate setpoints at about hz for secs of the vehicle's time (the telemetry is drained)."""
    t_end, wall_end = sim.t_s + secs, time.monotonic() + WALL_LIMIT_S
    while sim.t_s < t_end and time.monotonic() < wall_end:
        m.mav.set_attitude_target_send(0, 1, 1, 128, [1, 0, 0, 0], *rates, thrust)
        while m.recv_match(blocking=False) is not None:
            pass
        time.sleep(1.0 / hz)


def _h(sim: SimVehicle) -> float:
    return sim.vehicle.ground_d_m - sim.truth.pos_ned_m[2]


def _fly_rates_and_check(sim: SimVehicle, send, hover: float, up: float, down: float) -> None:
    """Climb above hover, descend below, roll and translate: the vehicle responds physically."""
    z0 = _h(sim)
    send(1.0, up)
    assert _h(sim) > z0 + 0.3, "did not climb"
    send(1.5, down)
    assert sim.truth.vel_ned_m_s[2] > 0.2, "did not descend"
    send(1.0, hover)
    y0 = sim.truth.pos_ned_m[1]
    send(0.4, hover + 0.01, (0.5, 0.0, 0.0))
    send(0.6, hover + 0.01)
    assert sim.truth.pos_ned_m[1] > y0 + 0.05 and sim.truth.vel_ned_m_s[1] > 0.2, "did not translate"


def test_pymavlink_px4_udp():
    port = free_port("udp")
    srv = UdpServer(SimVehicle("px4", seed=1), local_port=0, remote_port=port).start()
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        hb = m.wait_heartbeat(timeout=5)
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
        sim = srv.sim
        assert _cmd(m, 176, 1, 4, 3) == 0
        assert _cmd(m, 400, 1) == 0
        assert _cmd(m, 22, *([math.nan] * 7)) == 0
        assert _wait(sim, lambda: sim.mode_name == "AUTO.LOITER" and _h(sim) > 2.3, 8.0)
        assert _cmd(m, 176, 1, 6) == 1                         # no stream yet
        _stream(m, sim, 1.3, 0.476)
        m.mav.command_long_send(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0)
        _stream(m, sim, 0.1, 0.476)
        assert sim.mode_name == "OFFBOARD"
        _fly_rates_and_check(sim, lambda s, th, r=(0, 0, 0): _stream(m, sim, s, th, r), 0.476, 0.62, 0.36)
    finally:
        m.close()
        srv.stop()


def test_pymavlink_ardupilot_tcp():
    port = free_port("tcp")
    srv = TcpServer(SimVehicle("ardupilot", seed=1, boot_position_delay_s=0.0), port=port).start()
    m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        hb = m.wait_heartbeat(timeout=5)
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        sim = srv.sim
        assert _cmd(m, 176, 1, 4) == 0
        assert _cmd(m, 400, 1) == 0
        assert _cmd(m, 22, 0, 0, 0, 0, 0, 0, 2.5) == 0
        assert _wait(sim, lambda: _h(sim) > 2.3, 8.0)
        assert _cmd(m, 511, 30, 10000, 0) == 0
        assert _cmd(m, 511, 30, 10000, 1) == 2                  # DENIED: p3 must be 0
        assert m.recv_match(type="ATTITUDE", blocking=True, timeout=2) is not None
        # climb-rate meaning (GUID_OPTIONS = 0): 0.5 holds, above climbs, below descends
        _fly_rates_and_check(sim, lambda s, th, r=(0, 0, 0): _stream(m, sim, s, th, r), 0.5, 0.8, 0.2)
    finally:
        m.close()
        srv.stop()


def _vehicle_time_s(msg) -> float:
    """A telemetry message's stamp on the vehicle's boot clock (s)."""
    return msg.time_usec * 1e-6 if hasattr(msg, "time_usec") else msg.time_boot_ms * 1e-3


def test_udp_stub_holds_telemetry_rates_at_250hz():
    """SET_MESSAGE_INTERVAL at 4 ms is served at 250 Hz on the vehicle's own clock: the stamps
    step by one interval, or by a whole number of them where a datagram was lost (at most 5 %
    of the messages, loopback UDP under load). The stamps, not the wall clock, tell the rate: a
    loaded machine delays the packets, never their stamps, while a stream held to the 100 Hz
    autopilot tick, or one that drifts, steps off the 4 ms grid."""
    port = free_port("udp")
    srv = UdpServer(SimVehicle("px4", seed=1), local_port=0, remote_port=port).start()
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        assert m.wait_heartbeat(timeout=5) is not None
        assert _cmd(m, 511, 30, 4000) == 0            # ATTITUDE 250 Hz
        assert _cmd(m, 511, 105, 4000) == 0           # HIGHRES_IMU 250 Hz
        stamps: dict[str, list[float]] = {"ATTITUDE": [], "HIGHRES_IMU": []}
        t_from = None                                 # 0.1 s of vehicle time after the ACKs: new rates in force
        end = time.monotonic() + 30.0                 # a deadline only: the measurement is on the stamps
        while min(len(v) for v in stamps.values()) < 500 and time.monotonic() < end:
            x = m.recv_match(type=list(stamps), blocking=True, timeout=0.1)
            if x is None:
                continue
            t = _vehicle_time_s(x)
            if t_from is None:
                t_from = t + 0.1
            elif t >= t_from:
                stamps[x.get_type()].append(t)
    finally:
        m.close()
        srv.stop()
    for k, ts in stamps.items():
        assert len(ts) >= 500, (k, len(ts))
        steps = [round((b - a) * 1e3) / 4.0 for a, b in zip(ts, ts[1:])]    # in 4 ms intervals
        assert all(n >= 1 and n == int(n) for n in steps), (k, sorted(set(steps)))
        assert len(ts) >= 0.95 * (sum(steps) + 1), (k, len(ts), sum(steps) + 1)


def _mavsdk_fly(url: str, srv, autopilot: str) -> None:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action.action import Action
    from mavsdk.plugins.offboard.offboard import AttitudeRate, Offboard
    from mavsdk.plugins.param.param import Param
    from mavsdk.plugins.telemetry.telemetry import Telemetry

    sim = srv.sim
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER))
    try:
        drone.add_any_connection(url)
        system = drone.first_autopilot(10.0)
        assert system is not None
        action, offboard, telemetry = Action(system), Offboard(system), Telemetry(system)
        if autopilot == "ardupilot":
            Param(system).set_param_int("GUID_OPTIONS", 8)     # thrust = throttle
            assert sim.params["GUID_OPTIONS"] == 8
        for _ in range(20):
            try:
                action.arm()
                break
            except Exception:
                time.sleep(0.5)
        assert sim.armed
        if autopilot == "px4":
            action.takeoff()
            assert _wait(sim, lambda: sim.mode_name == "AUTO.LOITER" and _h(sim) > 2.2, 10.0)
            hover, up, down = 0.476, 0.62, 0.36
        else:
            # MAVSDK's takeoff for ArduPilot switches to GUIDED and sends NAV_TAKEOFF
            action.set_takeoff_altitude(2.5)
            action.takeoff()
            assert _wait(sim, lambda: _h(sim) > 2.2, 10.0)
            hover, up, down = 0.365, 0.46, 0.28
        del telemetry

        def send(secs: float, thrust: float, rates=(0.0, 0.0, 0.0)) -> None:
            offboard.set_attitude_rate(AttitudeRate(math.degrees(rates[0]), math.degrees(rates[1]),
                                                    math.degrees(rates[2]), thrust))
            _wait(sim, lambda: False, secs)

        offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, hover))
        _wait(sim, lambda: False, 1.2)     # MAVSDK re-sends it at 20 Hz; PX4 wants ~1 s of stream first
        offboard.start()
        assert _wait(sim, lambda: sim.mode_name in ("OFFBOARD", "GUIDED"), 3.0)
        _fly_rates_and_check(sim, send, hover, up, down)
        offboard.stop()
        action.land()
    finally:
        drone.destroy()


def test_mavsdk_px4_udp():
    port = free_port("udp")
    srv = UdpServer(SimVehicle("px4", seed=2), local_port=0, remote_port=port).start()
    try:
        _mavsdk_fly(f"udpin://127.0.0.1:{port}", srv, "px4")
    finally:
        srv.stop()


def test_mavsdk_ardupilot_tcp():
    port = free_port("tcp")
    srv = TcpServer(SimVehicle("ardupilot", seed=2, boot_position_delay_s=0.0), port=port).start()
    try:
        _mavsdk_fly(f"tcpout://127.0.0.1:{port}", srv, "ardupilot")
    finally:
        srv.stop()


def test_signed_udp_link_with_pymavlink_setup_signing():
    """serve(signing_key=...): a pymavlink client with the key gets ACKs; one without gets none."""
    from sitl.server import serve
    key = bytes(range(1, 33))
    port = free_port("udp")
    srv = serve("px4", port=port, signing_key=key)
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        # mavutil switches itself to MAVLink 2 on the first v2 packet (and drops signing state
        # set before), so set the key up after the first heartbeat
        assert m.wait_heartbeat(timeout=5) is not None
        m.setup_signing(key, sign_outgoing=True)
        assert _cmd(m, 512, 148) == 0                       # REQUEST_MESSAGE AUTOPILOT_VERSION
        m.mav.signing.sign_outgoing = False
        m.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
        assert _ack(m, 512, timeout=1.0) is None
        assert srv.sim.endpoint.rx_unsigned >= 1
        assert m.mav.signing.goodsig_count > 0 and m.mav.signing.badsig_count == 0   # it signs
    finally:
        m.close()
        srv.stop()
