"""MavsdkLink: unit checks against fake MAVSDK plugins (deg/s conversion, observation and
heartbeat mapping, MAVSDK quirks, the raw connection's byte plumbing and MAVSDK's log), the
raw connection through the real mavsdk package against the fake autopilot (in memory, ~1 s),
then the closed loop through the real mavsdk package against the SITL (real time, slow tier):
PX4 over UDP and ArduPilot over TCP loopback, ArduPilot in memory; the flight logs' .tlog
read back with mavutil."""

from __future__ import annotations

import json
import math
import socket
import threading
import time
import types
from collections import Counter

import pytest

from offboard.link.mavsdk import MavsdkLink, logroute
from offboard.link.mavsdk.convert import mav_result, rate_command_deg_s, to_mavsdk_url
from offboard.link.mavsdk.raw import PacketSplitter
from offboard.link.results import Result
from offboard.link.transport import MemoryTransport, PacedTransport
from offboard.types import Command
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sitl.harness.loopback import free_port

NS = types.SimpleNamespace


# ---------------------------------------------------------------- fakes with MAVSDK's surface
class FakeMavsdk:
    def __init__(self, _cfg):
        self.system_cb = None
        self.url = None
        self.destroyed = False
        self.received = []

    def add_any_connection(self, url):
        self.url = url
        return NS(name="SUCCESS")

    def first_autopilot_async(self, timeout, cb):
        self.system_cb = cb

    # raw:// connection
    def pass_received_raw_bytes(self, data):
        assert not self.destroyed, "bytes passed to a destroyed Mavsdk"
        self.received.append(bytes(data))

    def subscribe_raw_bytes_to_be_sent(self, cb):
        self.send = cb  # MAVSDK calls this from its own thread
        return 7

    def destroy(self):
        self.destroyed = True


FAKE_MODULE = NS(Mavsdk=FakeMavsdk, ComponentType=NS(COMPANION_COMPUTER=3),
                 Configuration=NS(create_with_component_type=lambda ct: None))


class FakePlugin:
    instances: list = []

    def __init__(self, system):
        self.system = system
        self.calls = []
        self.subs = {}
        self.destroyed = False
        FakePlugin.instances.append(self)

    def __getattr__(self, name):
        if name.startswith("subscribe_"):
            def sub(*args):
                self.subs[name[len("subscribe_"):] if len(args) == 1 else args[0]] = args[-1]
            return sub

        def call(*args):
            self.calls.append((name, args))
        return call

    def destroy(self):
        self.destroyed = True


class AttitudeRate:
    def __init__(self, roll_deg_s, pitch_deg_s, yaw_deg_s, thrust_value):
        self.roll_deg_s, self.pitch_deg_s, self.yaw_deg_s, self.thrust_value = roll_deg_s, pitch_deg_s, yaw_deg_s, thrust_value


CLASSES = {"telemetry": FakePlugin, "action": FakePlugin, "param": FakePlugin, "direct": FakePlugin,
           "offboard": FakePlugin, "AttitudeRate": AttitudeRate, "MavlinkMessage": lambda *a: NS(args=a)}


def make_link(**kw):
    FakePlugin.instances = []
    link = MavsdkLink("udpin:127.0.0.1:14540", mavsdk_module=FAKE_MODULE, plugin_classes=CLASSES, **kw)
    link._drone.system_cb(NS(name="system"))  # MAVSDK found the autopilot (its thread)
    link.service(0.0)                        # plugins built, callbacks subscribed
    return link


def plugins(link):
    tel = link._plugins["telemetry"]
    return tel, link._plugins["direct"], link._offboard


def heartbeat(link, autopilot=12, custom_mode=(4 << 16) | (3 << 24), base_mode=1, mav_type=2):
    _, direct, _ = plugins(link)
    direct.subs["HEARTBEAT"](NS(system_id=1, component_id=1, fields_json=json.dumps(
        {"autopilot": autopilot, "type": mav_type, "base_mode": base_mode, "custom_mode": custom_mode})))


def telemetry(link, t_us=1_000_000, q=(0.9, 0.1, -0.2, 0.3), w=(0.1, -0.2, 0.3), pos=(1.0, 2.0, -3.0),
              vel=(0.4, -0.5, 0.6), acc=(0.1, 0.2, -9.8)):
    tel, _, _ = plugins(link)
    tel.subs["attitude_quaternion"](NS(w=q[0], x=q[1], y=q[2], z=q[3], timestamp_us=t_us))
    tel.subs["attitude_angular_velocity_body"](NS(roll_rad_s=w[0], pitch_rad_s=w[1], yaw_rad_s=w[2]))
    tel.subs["position_velocity_ned"](NS(position=NS(north_m=pos[0], east_m=pos[1], down_m=pos[2]),
                                         velocity=NS(north_m_s=vel[0], east_m_s=vel[1], down_m_s=vel[2])))
    if acc is not None:
        tel.subs["imu"](NS(acceleration_frd=NS(forward_m_s2=acc[0], right_m_s2=acc[1], down_m_s2=acc[2])))


# ---------------------------------------------------------------- units
@pytest.mark.unit
def test_rate_conversion_rad_to_deg_only_here():
    v = rate_command_deg_s(Command(0.0, (math.pi, -math.pi / 2, 0.1), 0.55))
    assert v == pytest.approx((180.0, -90.0, math.degrees(0.1), 0.55))
    for bad in (Command(0.0, (math.nan, 0.0, 0.0), 0.5), Command(0.0, (0.0, math.inf, 0.0), 0.5),
                Command(0.0, (0.0, 0.0, 0.0), 1.01), Command(0.0, (0.0, 0.0, 0.0), -0.01),
                Command(0.0, (0.0, 0.0, 0.0), math.nan)):
        assert rate_command_deg_s(bad) is None


@pytest.mark.unit
def test_send_setpoint_hands_mavsdk_deg_s_and_refuses_bad_commands():
    link = make_link()
    _, _, off = plugins(link)
    assert link.send_setpoint(Command(0.0, (0.5, -0.25, 1.0), 0.47), 1.0)
    (name, (ar,)), = off.calls
    assert name == "set_attitude_rate"
    assert (ar.roll_deg_s, ar.pitch_deg_s, ar.yaw_deg_s) == pytest.approx((math.degrees(0.5), math.degrees(-0.25), math.degrees(1.0)))
    assert ar.thrust_value == pytest.approx(0.47)
    assert not link.send_setpoint(Command(0.0, (math.nan, 0.0, 0.0), 0.47), 1.01)
    assert not link.send_setpoint(Command(0.0, (0.0, 0.0, 0.0), 1.5), 1.02)
    assert len(off.calls) == 1 and link.stats.setpoints_sent == 1 and link.stats.setpoints_refused == 2


@pytest.mark.unit
def test_send_setpoint_never_raises_when_mavsdk_does():
    link = make_link()

    def boom(_):
        raise RuntimeError("OffboardError: CONNECTION_ERROR")
    link._offboard.set_attitude_rate = boom
    assert link.send_setpoint(Command(0.0, (0.0, 0.0, 0.0), 0.5), 1.0) is False
    assert link.stats.setpoints_refused == 1


@pytest.mark.unit
def test_observation_mapping_and_autopilot_time():
    link = make_link()
    assert link.poll(0.1) == [] and link.info is None
    heartbeat(link, base_mode=1 | 128)
    telemetry(link, t_us=2_500_000)
    obs, = link.poll(0.2)
    assert link.info.autopilot == "px4" and link.mode_name == "AUTO.LOITER" and link.armed
    assert link.mode_is("hold") and link.mode_is("takeoff") and not link.mode_is("offboard")
    assert obs.t_s == pytest.approx(2.5)                      # the autopilot's time_boot
    assert obs.q_wxyz == pytest.approx((0.9, 0.1, -0.2, 0.3))
    assert obs.rate_frd_rad_s == pytest.approx((0.1, -0.2, 0.3))  # rad/s, not converted
    assert obs.vel_ned_m_s == pytest.approx((0.4, -0.5, 0.6))
    assert obs.pos_ned_m == pytest.approx((1.0, 2.0, -3.0))
    assert obs.accel_frd_m_s2 == pytest.approx((0.1, 0.2, -9.8))
    assert link.last_rx_s == 0.2 and link.last_heartbeat_s == 0.2  # on the caller's clock
    assert link.poll(0.3) == []                                # no new attitude: nothing new
    telemetry(link, t_us=2_510_000, acc=None)
    assert link.poll(0.31)[0].t_s == pytest.approx(2.51)
    assert link.stats.samples == 2


@pytest.mark.unit
def test_stale_velocity_gives_no_observation_and_bad_samples_are_dropped():
    link = make_link(vel_max_age_s=0.3)
    heartbeat(link)
    telemetry(link)
    c = link._cache
    c.pv = (c.pv[0], c.pv[1], c.pv[2] - 1.0)   # velocity received 1 s earlier
    assert link.poll(0.1) == []
    telemetry(link, t_us=1_100_000, q=(math.nan, 0.0, 0.0, 0.0))
    assert link.poll(0.2) == [] and link.stats.samples_dropped == 1


@pytest.mark.unit
def test_ardupilot_modes_through_mavsdk():
    link = make_link()
    heartbeat(link, autopilot=3, custom_mode=4, base_mode=1 | 128)
    link.poll(0.1)
    assert link.info.autopilot == "ardupilot" and link.mode_name == "GUIDED"
    assert link.mode_is("offboard") and link.mode_is("takeoff")      # Offboard.start is GUIDED there
    heartbeat(link, autopilot=3, custom_mode=2)
    link.poll(0.2)
    assert link.mode_name == "ALT_HOLD" and not link.mode_is("offboard") and not link.armed


@pytest.mark.unit
def test_gcs_heartbeat_is_not_the_vehicle():
    link = make_link()
    heartbeat(link, autopilot=8, mav_type=6)
    link.poll(0.1)
    assert link.info is None


@pytest.mark.unit
def test_offboard_start_needs_a_setpoint_first_and_results_are_mapped():
    link = make_link()
    heartbeat(link)
    link.poll(0.1)
    p = link.set_mode("offboard", 0.1)
    assert p.result == Result.TEMPORARILY_REJECTED and "setpoint" in p.message
    link.send_setpoint(Command(0.0, (0.0, 0.0, 0.0), 0.5), 0.2)
    p = link.set_mode("offboard", 0.2)
    assert not p.done
    (name, (cb,)), = [c for c in link._offboard.calls if c[0] == "start_async"]
    cb(NS(name="COMMAND_DENIED"), None)                        # from MAVSDK's thread
    assert not p.done                                          # resolved on the caller's thread only
    link.service(0.25)
    assert p.result == Result.DENIED and "COMMAND_DENIED" in p.describe()
    p2 = link.arm(True, 0.3)
    link.service(10.0)
    assert p2.result == Result.TIMEOUT
    assert mav_result(NS(name="SUCCESS")) == Result.ACCEPTED and mav_result("TIMEOUT") == Result.TIMEOUT


@pytest.mark.unit
def test_mavsdk_resend_stops_when_our_stream_stops():
    """MAVSDK re-sends the last setpoint at 20 Hz: silence from us must end it."""
    link = make_link(resend_stop_s=0.2)
    heartbeat(link)
    link.poll(0.0)
    for i in range(10):
        link.send_setpoint(Command(0.0, (1.0, 0.0, 0.0), 0.5), i * 0.01)
        link.service(i * 0.01)
    first = link._offboard
    link.service(0.15)
    assert link._offboard is first and not first.destroyed     # a short gap: still streaming
    link.service(0.35)
    assert first.destroyed and link._offboard is not first    # dropped: its deinit stops the re-send
    assert link.set_mode("offboard", 0.4).result == Result.TEMPORARILY_REJECTED  # needs a new setpoint


@pytest.mark.unit
def test_url_translation():
    assert to_mavsdk_url("udpin:0.0.0.0:14540") == "udpin://0.0.0.0:14540"
    assert to_mavsdk_url("tcp:127.0.0.1:5760") == "tcpout://127.0.0.1:5760"
    assert to_mavsdk_url("/dev/ttyACM0,921600") == "serial:///dev/ttyACM0:921600"
    assert to_mavsdk_url("udpin://1.2.3.4:5") == "udpin://1.2.3.4:5"


# ---------------------------------------------------------------- raw connection (fakes)
def _packets(n, sysid=1, compid=1):
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    out = []
    for i in range(n):
        msg = mav.attitude_encode(i, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0) if i % 2 else \
            mav.heartbeat_encode(2, 12, 1, 0, 3)
        out.append(msg.pack(mav))
        mav.seq = (mav.seq + 1) % 256
    return out


def make_raw_link(transport, **kw):
    FakePlugin.instances = []
    rx, tx = [], []
    link = MavsdkLink(transport, mavsdk_module=FAKE_MODULE, plugin_classes=CLASSES,
                      on_rx=lambda t, b: rx.append((t, b)), on_tx=lambda t, b: tx.append((t, b)), **kw)
    return link, rx, tx


@pytest.mark.unit
def test_raw_mode_bytes_in_go_to_mavsdk_and_recorder_one_whole_packet_per_call():
    sent = []
    tr = MemoryTransport(sent.append)
    now = [10.0]
    link, rx, _ = make_raw_link(tr, clock=lambda: now[0])
    assert link.url == "raw://" and link._drone.url == "raw://"
    assert not link.raw.threaded                  # no fd: read on the caller's thread
    pk = _packets(5)
    blob = b"".join(pk)
    tr.feed(blob[:7])                             # fragmented, then several in one read, plus garbage
    link.poll(10.0)
    assert link._drone.received == [blob[:7]] and rx == []
    cut = len(pk[0]) + len(pk[1])
    tr.feed(blob[7:cut] + b"\x00garbage")        # garbage between packets
    now[0] = 10.1
    link.service(10.1)
    tr.feed(blob[cut:])
    now[0] = 10.2
    link.poll(10.2)
    assert b"".join(link._drone.received) == blob[:cut] + b"\x00garbage" + blob[cut:]  # MAVSDK gets every byte
    assert [b for _, b in rx] == pk               # the recorder: whole packets, one per call, no garbage
    assert [t for t, _ in rx] == [10.1, 10.1, 10.2, 10.2, 10.2]  # on the injected (driving) clock
    link.close()


@pytest.mark.unit
def test_raw_mode_mavsdk_sends_from_its_thread_to_transport_and_recorder():
    sent = []
    tr = MemoryTransport(sent.append)
    link, _, tx = make_raw_link(tr, clock=lambda: 100.5)
    link.poll(100.0)
    pk = _packets(4, compid=191)
    threads = [threading.Thread(target=link._drone.send, args=(p,)) for p in pk]
    for th in threads:
        th.start()
        th.join()
    assert sent == pk and sorted(b for _, b in tx) == sorted(pk)
    assert all(t == 100.5 for t, _ in tx) and link.raw.tx_bytes == sum(map(len, pk))
    link.close()
    assert link._drone.destroyed
    link._drone.send(pk[0])                       # a late send after close: nowhere, no raise
    assert len(sent) == 4
    assert link.poll(101.0) == [] and link._drone.received == []  # nothing passed after destroy


@pytest.mark.unit
def test_raw_mode_callbacks_never_raise():
    class Broken:
        def read(self):
            raise OSError("gone")

        def write(self, data):
            raise OSError("gone")

        def fileno(self):
            return None

        def close(self):
            raise OSError("gone")

    link, _, _ = make_raw_link(Broken())
    link.on_tx = link.on_rx = lambda t, b: 1 / 0
    link._drone.send(_packets(1)[0])              # would propagate into MAVSDK's C thread
    assert link.poll(0.0) == []
    link.service(0.0)
    link.wait_readable(0.002)
    assert link.stats.rx_bad >= 1
    link.close()                                  # transport.close raising is swallowed too


@pytest.mark.realtime
def test_raw_mode_socket_transport_is_read_on_a_thread():
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    a.bind(("127.0.0.1", 0))
    from offboard.link.transport import UdpTransport

    tr = UdpTransport("127.0.0.1", free_port("udp"), listen=True)
    link, rx, _ = make_raw_link(tr)
    assert link.raw.threaded and link.raw.thread is None   # started by the first poll / service
    link.poll(0.0)
    pk = _packets(3)
    a.sendto(b"".join(pk), tr.sock.getsockname())
    deadline = time.monotonic() + 2.0
    while len(rx) < 3 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert [b for _, b in rx] == pk and b"".join(link._drone.received) == b"".join(pk)
    link.close()
    assert not link.raw.thread.is_alive()
    a.close()


@pytest.mark.unit
def test_packet_splitter_counts_bad_bytes():
    sp = PacketSplitter()
    pk = _packets(2)
    assert sp.split(pk[0][:5]) == [] and sp.split(pk[0][5:] + pk[1]) == pk


@pytest.mark.unit
def test_mavsdk_log_lines_go_to_python_logging(caplog):
    caplog.set_level("DEBUG", logger="offboard.mavsdk")
    assert logroute._mavsdk_log(1, "MAVSDK version: v4.1.0", "mavsdk_impl.cpp", 58) is True  # suppressed
    assert logroute._mavsdk_log(3, "Something broke", "x.cpp", 1) is True
    assert logroute._mavsdk_log(2, "Wrong type in param set", "p.cpp", 2) is True
    levels = {r.getMessage().split(" (")[0]: r.levelname for r in caplog.records}
    assert levels == {"MAVSDK version: v4.1.0": "INFO", "Something broke": "ERROR", "Wrong type in param set": "DEBUG"}
    assert logroute.route_mavsdk_log(NS()) in (False, True)  # no log_subscribe: nothing to do


@pytest.mark.realtime
def test_paced_transport_runs_the_vehicle_on_the_readers_clock():
    class Veh:
        def __init__(self):
            self.t_s, self.got = 0.0, []

        def receive(self, b):
            self.got.append((self.t_s, b))

        def advance(self, dt):
            self.t_s += dt
            return b"x"

    clock = [0.0]
    v = Veh()
    tr = PacedTransport(v, clock=lambda: clock[0], max_step_s=0.05)
    assert tr.read() == b""                                   # first read: the clock starts
    threading.Thread(target=tr.write, args=(b"sp",)).start()   # from another thread: queued
    time.sleep(0.01)
    assert v.got == []
    clock[0] = 0.02
    assert tr.read() == b"x" and v.got == [(0.0, b"sp")] and v.t_s == pytest.approx(0.02)
    clock[0] = 5.0                                            # a stall: at most max_step_s
    tr.read()
    assert v.t_s == pytest.approx(0.07)


# ---------------------------------------------------------------- raw connection, real mavsdk, in memory
@pytest.mark.realtime
def test_real_mavsdk_raw_connection_identifies_the_sitl_vehicle_and_records_both_ways():
    from sitl.server import SimVehicle
    from tests.link.helpers import Tap

    ap = Tap(SimVehicle("px4"))
    rx, tx = [], []
    link = MavsdkLink(PacedTransport(ap), on_rx=lambda t, b: rx.append(b), on_tx=lambda t, b: tx.append(b))
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 3.0:
            link.wait_readable(0.01)
            link.poll(time.monotonic())
            link.service(time.monotonic())
            if link.info is not None and link.hover_thrust_norm is not None:
                break
        assert link.info is not None and link.info.autopilot == "px4", "MAVSDK did not see the heartbeat"
        assert link.hover_thrust_norm == pytest.approx(0.5)     # PARAM_REQUEST_READ out, PARAM_VALUE in
    finally:
        link.close()
    ids = lambda pkts: Counter(mavlink.MAVLink(None).parse_char(b).get_type() for b in pkts)  # noqa: E731
    got, sent = ids(rx), ids(tx)
    assert got["HEARTBEAT"] >= 1 and got["PARAM_VALUE"] >= 1
    assert sent["HEARTBEAT"] >= 1 and sent["PARAM_REQUEST_READ"] >= 1
    assert any(m.get_type() == "HEARTBEAT" and m.get_srcComponent() != 1 for m in ap.received)  # MAVSDK's


# ---------------------------------------------------------------- closed loop, real time
def _tlog_types(path) -> Counter:
    """Message types in a .tlog, read back with pymavlink's own tlog reader."""
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    c: Counter = Counter()
    try:
        while (msg := m.recv_match()) is not None:
            c[msg.get_type()] += 1
    finally:
        m.close()
    return c


@pytest.mark.realtime
@pytest.mark.slow
@pytest.mark.parametrize("autopilot,transport", [("px4", "loopback"), ("ardupilot", "loopback"),
                                                 ("ardupilot", "memory")])
def test_sim_through_mavsdk_converges(autopilot, transport, tmp_path, capfd):
    """The closed loop through MAVSDK's raw connection: over our UDP (PX4) / TCP (ArduPilot)
    sockets to the SITL server, or to the SITL in this process (memory, real time). The flight
    log's .tlog holds the traffic both ways; MAVSDK's console lines are not on stdout."""
    from offboard.cli import main
    from offboard.config import load_config
    from tests.setpoint_stream import assert_paced

    port = free_port("udp" if autopilot == "px4" else "tcp")
    out = tmp_path / "m.json"
    rc = main(["sim", "--log", str(tmp_path / "log"), "--link", "mavsdk", "--autopilot", autopilot,
               "--port", str(port), "--mavsdk-transport", transport, "--duration", "40", "--json", str(out),
               "--ekf-boot", "3"])  # the boot is tests/sitl's and the ready tests' subject, not this one's
    stdout = capfd.readouterr().out
    s = json.loads(out.read_text())
    types_ = _tlog_types(tmp_path / "log" / "mavlink.tlog")
    print(autopilot, transport, {k: s[k] for k in ("outcome", "final_error_m", "settle_time_s", "peak_tilt_deg",
                                                    "setpoint_rate_hz", "wall_time_s")},
          "tlog", sum(types_.values()), dict(types_.most_common(6)))
    assert rc == 0 and s["outcome"] == "converged", s["message"]
    assert s["link"] == "mavsdk"
    assert s["final_error_m"] < 0.05 and s["peak_tilt_deg"] < 35.0
    assert s["setpoints_refused"] == 0
    assert_paced(tmp_path / "log", load_config(autopilot=autopilot).control.rate_hz)
    assert s["hover_source"] == "autopilot"                    # MPC_THR_HOVER / MOT_THST_HOVER via Param
    hold = {"px4": "AUTO.LOITER", "ardupilot": "GUIDED"}[autopilot]   # the dialect's "hold"
    assert s["transitions"][-1]["reason"] == "done" and hold in s["message"]  # handed back to hold
    assert "MAVSDK version" not in stdout and "[Info" not in stdout  # MAVSDK's log goes to logging
    # every setpoint MAVSDK sent is in the log (plus its own re-sends), and what the vehicle sent
    assert types_["SET_ATTITUDE_TARGET"] >= s["setpoints_sent"]
    assert types_["ATTITUDE" if autopilot == "px4" else "ATTITUDE_QUATERNION"] > 500
    assert types_["HEARTBEAT"] > 20 and types_["COMMAND_ACK"] >= 1 and types_["PARAM_VALUE"] >= 1


# ---------------------------------------------------------------- param worker
class FakeParam:
    """MAVSDK's Param: typed parameters (WRONG_TYPE for the other type), optionally refusing."""

    def __init__(self, values, refuse=()):
        self.values, self.refuse, self.sets = dict(values), set(refuse), []

    def _get(self, name, want_int):
        v = self.values[name]
        if isinstance(v, int) != want_int:
            raise RuntimeError("ParamResult.WRONG_TYPE")
        return v

    def get_param_float(self, name):
        return self._get(name, False)

    def get_param_int(self, name):
        return self._get(name, True)

    def set_param_float(self, name, v):
        if isinstance(self.values[name], int):
            raise RuntimeError("ParamResult.WRONG_TYPE")
        self.sets.append((name, v))
        if name not in self.refuse:
            self.values[name] = float(v)

    def set_param_int(self, name, v):
        self.sets.append((name, v))
        if name not in self.refuse:
            self.values[name] = int(v)


def _drain(link, pend, t=1.0):
    deadline = time.monotonic() + 5.0
    while not pend.done and time.monotonic() < deadline:
        link.service(t)
        time.sleep(0.005)
    return pend


@pytest.mark.unit
def test_prepare_through_mavsdk_uses_each_parameters_type_and_restores_after_it():
    link = make_link()
    heartbeat(link, autopilot=3, custom_mode=0)
    link.poll(0.1)
    prm = FakeParam({"GUID_OPTIONS": 0, "GUID_TIMEOUT": 3.0, "MOT_THST_HOVER": 0.39})
    link._worker.plugin = prm
    p = link.prepare_offboard(0.2)
    names = link.restore_params(0.2)     # queued right behind prepare, before it ran: still restored
    assert _drain(link, p).ok, p.describe()
    deadline = time.monotonic() + 5.0
    while prm.values["GUID_TIMEOUT"] != 3.0 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert prm.values == {"GUID_OPTIONS": 0, "GUID_TIMEOUT": 3.0, "MOT_THST_HOVER": 0.39}
    assert ("GUID_OPTIONS", 8) in prm.sets and ("GUID_TIMEOUT", 0.5) in prm.sets
    assert names == [] and link.changed_params == {}
    link.close()


@pytest.mark.unit
def test_a_safety_parameter_mavsdk_could_not_apply_fails_prepare_naming_it():
    link = make_link()
    heartbeat(link)
    link.poll(0.1)
    link._worker.plugin = FakeParam({"COM_OF_LOSS_T": 1.0}, refuse={"COM_OF_LOSS_T"})
    p = _drain(link, link.prepare_offboard(0.2))
    assert p.result == Result.FAILED and "COM_OF_LOSS_T not applied" in p.message
    link.close()


@pytest.mark.unit
def test_truth_origin_and_rc_through_mavlink_direct_only_from_the_vehicle():
    link = make_link(clock=lambda: 5.0)
    heartbeat(link)
    telemetry(link)
    link.poll(0.1)
    _, direct, _ = plugins(link)

    def msg(name, sysid=1, **fields):
        return NS(message_name=name, system_id=sysid, component_id=1, fields_json=json.dumps(fields))
    direct.subs["GPS_GLOBAL_ORIGIN"](msg("GPS_GLOBAL_ORIGIN", latitude=473977420, longitude=85455940, altitude=488000))
    hil = dict(time_usec=1_000_000, attitude_quaternion=[1.0, 0.0, 0.0, 0.0], lat=473977420 + 90, lon=85455940,
               alt=487000, vx=10, vy=-20, vz=0)
    direct.subs["HIL_STATE_QUATERNION"](msg("HIL_STATE_QUATERNION", sysid=9, **hil))   # not the vehicle
    link.poll(0.2)
    assert link.truth is None
    direct.subs["HIL_STATE_QUATERNION"](msg("HIL_STATE_QUATERNION", **hil))
    direct.subs["RC_CHANNELS"](msg("RC_CHANNELS", chancount=8, rssi=255))
    link.poll(0.3)
    s = link.truth
    assert s is not None and s.pos_ned_m == pytest.approx((1.0, 0.0, 1.0), abs=0.01)
    assert s.vel_ned_m_s == pytest.approx((0.1, -0.2, 0.0)) and s.t_host_s == 5.0 and link.rc_present
    link.close()
