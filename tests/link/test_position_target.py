"""VehicleLink.send_position_target: a baseline's target as SET_POSITION_TARGET_LOCAL_NED
(MAV_FRAME_LOCAL_NED, position_target_fields) through the pymavlink link (against the SITL's
vehicle endpoint, in memory) and the MAVSDK link (MavlinkDirect: fakes of its surface, then the
real mavsdk package against the SITL in memory); a non-finite target is refused, not sent."""

from __future__ import annotations

import math
import time
import types

import pytest

from offboard.baselines.setpoints import (MASK_POSITION, MASK_POSITION_YAW, MASK_VELOCITY_YAW_RATE,
                                          PositionSetpoint, VelocitySetpoint)
from tests.link.helpers import make, run, until

VEL = VelocitySetpoint(1.0, (0.4, -0.3, 0.1), 0.2)
POS = PositionSetpoint(1.0, (1.5, -1.0, -3.0), None)
BAD = [VelocitySetpoint(1.0, (math.nan, 0.0, 0.0), 0.0), VelocitySetpoint(1.0, (0.0, 0.0, 0.0), math.inf),
       PositionSetpoint(1.0, (0.0, math.nan, -2.0), None), PositionSetpoint(1.0, (0.0, 0.0, -2.0), math.nan),
       "not a setpoint", None]


def _fields(m):
    return (m.coordinate_frame, m.type_mask, (m.x, m.y, m.z), (m.vx, m.vy, m.vz), m.yaw, m.yaw_rate)


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_pymavlink_link_packs_the_fields_and_refuses_non_finite(autopilot):
    tap, tr, link = make(autopilot, boot_position_delay_s=0.0)
    assert until(tap, tr, link, lambda: link.info is not None)
    assert link.send_position_target(VEL, tap.t_s)
    assert link.send_position_target(POS, tap.t_s)
    assert link.send_position_target(PositionSetpoint(1.0, (0.0, 0.0, -2.0), 0.5), tap.t_s)
    for sp in BAD:
        assert link.send_position_target(sp, tap.t_s) is False
    run(tap, tr, link, 0.02)
    got = tap.sent("SET_POSITION_TARGET_LOCAL_NED")
    assert [_fields(m) for m in got] == [
        (1, MASK_VELOCITY_YAW_RATE, (0.0, 0.0, 0.0), pytest.approx(VEL.vel_ned_m_s), 0.0, pytest.approx(0.2)),
        (1, MASK_POSITION, pytest.approx(POS.pos_ned_m), (0.0, 0.0, 0.0), 0.0, 0.0),
        (1, MASK_POSITION_YAW, pytest.approx((0.0, 0.0, -2.0)), (0.0, 0.0, 0.0), pytest.approx(0.5), 0.0)]
    assert all((m.target_system, m.target_component) == (link.info.system_id, link.info.component_id) for m in got)
    assert link.stats.setpoints_sent == 3 and link.stats.setpoints_refused == len(BAD)


# ---------------------------------------------------------------- MAVSDK: fakes of its surface
NS = types.SimpleNamespace


class _Mavsdk:
    def __init__(self, _cfg):
        self.system_cb = None

    def add_any_connection(self, url):
        return NS(name="SUCCESS")

    def first_autopilot_async(self, timeout, cb):
        self.system_cb = cb

    def destroy(self):
        pass


class _Plugin:
    """Any MAVSDK plugin: records calls, keeps subscriptions."""

    def __init__(self, system):
        self.calls, self.subs = [], {}

    def __getattr__(self, name):
        if name.startswith("subscribe_"):
            def sub(*args):
                self.subs[name[len("subscribe_"):] if len(args) == 1 else args[0]] = args[-1]
            return sub
        return lambda *args: self.calls.append((name, args))

    def destroy(self):
        pass


def make_fake_mavsdk_link():
    """A MavsdkLink on fakes, its autopilot (PX4 1/1) found and identified."""
    import json

    from offboard.link.mavsdk import MavsdkLink

    module = NS(Mavsdk=_Mavsdk, ComponentType=NS(COMPANION_COMPUTER=3), Configuration=NS(create_with_component_type=lambda ct: None))
    classes = {"telemetry": _Plugin, "action": _Plugin, "param": _Plugin, "direct": _Plugin, "offboard": _Plugin,
               "AttitudeRate": tuple, "MavlinkMessage": lambda *a: NS(args=a)}
    link = MavsdkLink("udpin:127.0.0.1:14540", mavsdk_module=module, plugin_classes=classes)
    link._drone.system_cb(NS(name="system"))
    link.service(0.0)
    link._plugins["direct"].subs["HEARTBEAT"](NS(system_id=1, component_id=1, fields_json=json.dumps(
        {"autopilot": 12, "type": 2, "base_mode": 1, "custom_mode": (4 << 16) | (3 << 24)})))
    link.service(0.1)
    return link
@pytest.mark.unit
def test_mavsdk_link_sends_the_same_fields_over_mavlink_direct():
    import json

    link = make_fake_mavsdk_link()
    direct, off = link._plugins["direct"], link._offboard
    n0 = len(direct.calls)
    assert link.send_position_target(VEL, 2.5) and link.send_position_target(POS, 2.6)
    for sp in BAD:
        assert link.send_position_target(sp, 2.7) is False
    sent = [args[0].args for name, args in direct.calls[n0:] if name == "send_message"]
    assert len(sent) == 2 and not off.calls          # not through the Offboard plugin (no 20 Hz re-send)
    (name, _, _, ts, tc, js), (_, _, _, _, _, js2) = sent
    f, f2 = json.loads(js), json.loads(js2)
    assert name == "SET_POSITION_TARGET_LOCAL_NED" and (ts, tc) == (1, 1) and f["time_boot_ms"] == 2500
    assert (f["coordinate_frame"], f["type_mask"], f["vx"], f["vy"], f["vz"], f["yaw_rate"]) == (
        1, MASK_VELOCITY_YAW_RATE, 0.4, -0.3, 0.1, 0.2)
    assert (f2["type_mask"], f2["x"], f2["y"], f2["z"]) == (MASK_POSITION, 1.5, -1.0, -3.0)
    assert link.stats.setpoints_sent == 2 and link.stats.setpoints_refused == len(BAD)


@pytest.mark.unit
def test_mavsdk_send_position_target_never_raises():
    link = make_fake_mavsdk_link()

    def boom(_msg):
        raise RuntimeError("MavlinkDirectError: CONNECTION_ERROR")
    link._plugins["direct"].send_message = boom
    assert link.send_position_target(VEL, 1.0) is False and link.stats.setpoints_refused == 1


# ---------------------------------------------------------------- the real mavsdk package, SITL in memory
@pytest.mark.realtime
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_real_mavsdk_delivers_the_target_the_sitl_decodes(autopilot):
    """Through the real package's raw connection to the SITL (PacedTransport, real time): the
    SITL decodes our exact message (that it flies it in "guided": tests/sitl/test_dialect_contract.py)."""
    from offboard.link.mavsdk import MavsdkLink
    from offboard.link.transport import PacedTransport
    from sitl.server import SimVehicle
    from tests.link.helpers import Tap

    tap = Tap(SimVehicle(autopilot, boot_position_delay_s=0.0))
    link = MavsdkLink(PacedTransport(tap))

    def spin(seconds, every=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            link.wait_readable(0.01)
            now = time.monotonic()
            link.poll(now)
            link.service(now)
            if every is not None:
                every(now)
    try:
        end = time.monotonic() + 5.0
        while link.info is None and time.monotonic() < end:
            spin(0.05)
        assert link.info is not None, "MAVSDK did not find the SITL"
        sp = VelocitySetpoint(0.0, (1.0, 0.0, 0.0), 0.0)
        spin(0.3, lambda now: link.send_position_target(sp, now))
        got = tap.sent("SET_POSITION_TARGET_LOCAL_NED")
        assert got and {(m.coordinate_frame, m.type_mask, m.vx, m.vy, m.vz) for m in got} == {
            (1, MASK_VELOCITY_YAW_RATE, 1.0, 0.0, 0.0)}
        assert all((m.target_system, m.target_component) == (1, 1) for m in got)
        assert link.stats.setpoints_refused == 0
    finally:
        link.close()


@pytest.mark.realtime
@pytest.mark.slow
def test_sim_ibvs_through_mavsdk_converges(tmp_path):
    """The whole loop through MAVSDK (raw connection over UDP loopback to the SITL server, PX4):
    OFFBOARD by DO_SET_MODE (not Offboard.start: nothing of ours is in the Offboard plugin), the
    targets over MavlinkDirect, handed back to AUTO.LOITER holding. ~20 s of wall clock."""
    import json

    from offboard.cli import main
    from sitl.harness.loopback import free_port

    port = free_port("udp")
    out = tmp_path / "m.json"
    # the subject is the link, not the baseline: PX4's recorded velocity error would leave
    # IBVS, which flies on it, off the goal (tests/closed_loop/test_laws_on_recorded_errors.py)
    rc = main(["sim", "--link", "mavsdk", "--controller", "ibvs", "--port", str(port), "--duration", "20",
               "--estimate-errors", "position", "--json", str(out), "--no-log"])
    r = json.loads(out.read_text())
    print({k: r[k] for k in ("outcome", "final_error_m", "settle_time_s", "setpoint_rate_hz", "wall_time_s")})
    assert rc == 0 and r["outcome"] == "converged" and r["controller"] == "ibvs", r["message"]
    assert r["link"] == "mavsdk" and r["final_error_m"] < 0.05 and r["setpoints_refused"] == 0
    assert r["handback_mode"] == "AUTO.LOITER" and r["handback_hold_ok"] is True
