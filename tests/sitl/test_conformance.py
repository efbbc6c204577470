"""The flavours speak like the real autopilots: for each message the product reads, the real
SITL's whole mission (../shared/logs/real-sitl/*.tlog.xz, read with pymavlink's mavutil) and
the flavour's whole default mission (decoded by pymavlink from what the SITL emits) agree on
whether it is sent, at what rate, and on the fields the product reads. Each difference kept on
purpose is named in DIFFERENCES and asserted as such."""

from __future__ import annotations

import math

import pytest

from offboard.config import load_config
from sitl.harness.lockstep import fly_lockstep
from offboard.runtime.machine import MissionParams
from sitl.camera import SimCamera
from sitl.server import SimVehicle
from tests.real_sitl import real_tlog, require_recordings
from tests.sitl.conformance_traffic import Tap, read_tlog

# one worker for the module: its module-scoped flights and recordings are paid once
pytestmark = [pytest.mark.lockstep, pytest.mark.xdist_group("conformance")]

REAL = {"ardupilot": "arducopter-4.7dev-from-boot.tlog.xz", "px4": "px4-1.18-sih-from-boot.tlog.xz"}

# what differs on purpose, by flavour: message -> why
DIFFERENCES = {
    "ardupilot": {
        "HOME_POSITION": "sent by the real one when its origin is set and at arming; the product does not read it",
        "vtol_state": "EXTENDED_SYS_STATE.vtol_state 3 (MC) on ArduCopter, 0 here; the product reads landed_state only",
        "LOITER": "the real mission handed back to LOITER (the bug this suite guards); the flavour's ends in GUIDED",
        "origin-time": "the real EKF sets its origin ~20 s before it uses GPS; the flavour does both at once",
    },
    "px4": {
        "Preflight Fail": "PX4 says 'Preflight Fail: no heading reference' on its console before the product "
                          "connected; the recorded link holds no boot STATUSTEXT",
        "SYS_STATUS present": "the present mask's bits outside those the product reads differ",
        "no-heading phase": "the flavour's first BOOT_HEADING_DELAY_S without a heading (ESTIMATOR_STATUS "
                            "flags 165) precede the recording, which began 3 s after PX4 booted",
        "HEARTBEAT rate": "PX4 1.18 kept HEARTBEAT at 1 Hz although the product asked for 10 Hz; the flavour "
                          "honours the request (a pilot's mode switch is seen within 0.1 s here, within 1 s there)",
    },
}


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    require_recordings()
    tmp = tmp_path_factory.mktemp("real-tlogs")
    return {ap: read_tlog(real_tlog(name, tmp)) for ap, name in REAL.items()}


@pytest.fixture(scope="module")
def flavour():
    out = {}
    for ap in ("ardupilot", "px4"):
        cfg = load_config(None, autopilot=ap)
        cam = SimCamera(cfg.target.points_m, cfg.camera.mount_rpy_deg, cfg.camera.fov_deg, cfg.camera.noise_rad, seed=0)
        v = Tap(SimVehicle(ap, seed=0, start_pos_ned_m=(1.5, -1.0, 0.0)))
        r = fly_lockstep(v, cfg, MissionParams(takeoff_alt_m=3.0, servo_duration_s=30.0), autopilot=ap,
                         bearings=lambda tr, cam=cam: cam.observe(tr.pos_ned_m, tr.q_wxyz), max_time_s=90.0)
        assert r.outcome == "converged", r.message
        out[ap] = dict(v.by)
    return out


def rate_hz(msgs) -> float:
    if len(msgs) < 2:
        return 0.0
    return (len(msgs) - 1) / (msgs[-1][0] - msgs[0][0])


def runs(values):
    """Consecutive distinct values, in order."""
    out = []
    for x in values:
        if not out or out[-1] != x:
            out.append(x)
    return out


# messages the product reads that stream, with the rate it asks for (the same on both)
STREAMED = {"ardupilot": ("HEARTBEAT", "EXTENDED_SYS_STATE", "RC_CHANNELS", "LOCAL_POSITION_NED",
                          "ATTITUDE_QUATERNION", "RAW_IMU", "SIM_STATE"),
            "px4": ("HEARTBEAT", "EXTENDED_SYS_STATE", "SYS_STATUS", "ESTIMATOR_STATUS", "LOCAL_POSITION_NED",
                    "ATTITUDE_QUATERNION", "HIGHRES_IMU", "HIL_STATE_QUATERNION")}


@pytest.mark.parametrize("ap", ["ardupilot", "px4"])
def test_what_the_real_one_streams_the_flavour_streams_at_a_comparable_rate(real, flavour, ap):
    for name in STREAMED[ap]:
        r, f = rate_hz(real[ap].get(name, [])), rate_hz(flavour[ap].get(name, []))
        if ap == "px4" and name == "HEARTBEAT":   # DIFFERENCES: HEARTBEAT rate
            assert 0.8 < r < 1.2 and 9.0 < f < 11.0, (r, f)
            continue
        assert r > 0, f"the real {ap} did not send {name}: the list is wrong"
        assert 0.6 < f / r < 1.6, f"{ap} {name}: real {r:.2f} Hz, flavour {f:.2f} Hz"


def test_rc_channels_as_the_real_ardupilot_sitl_sends_them_without_a_transmitter(real, flavour):
    for name, traffic in (("real", real["ardupilot"]), ("flavour", flavour["ardupilot"])):
        got = {(m.chancount, m.rssi, m.chan3_raw) for _, m in traffic["RC_CHANNELS"]}
        assert got == {(8, 255, 1000)}, name
    r, f = real["ardupilot"]["RC_CHANNELS"][0][1], flavour["ardupilot"]["RC_CHANNELS"][0][1]
    assert [getattr(f, f"chan{i}_raw") for i in range(1, 19)] == [getattr(r, f"chan{i}_raw") for i in range(1, 19)]


def test_px4_without_rc_sends_no_rc_channels(real, flavour):
    assert "RC_CHANNELS" not in real["px4"] and "RC_CHANNELS" not in flavour["px4"]


def _mode_runs(traffic, stop_at=None):
    seq = runs(m.custom_mode for _, m in traffic["HEARTBEAT"])
    return seq[:seq.index(stop_at) + 1] if stop_at in seq else seq


def test_heartbeat_modes_through_the_mission(real, flavour):
    # ArduCopter: STABILIZE -> GUIDED (takeoff) -> GUIDED_NOGPS (servo) -> BRAKE; then the
    # real one went to LOITER (DIFFERENCES: the bug), the flavour to GUIDED
    assert _mode_runs(real["ardupilot"], 17) == _mode_runs(flavour["ardupilot"], 17) == [0, 4, 20, 17]
    assert _mode_runs(real["ardupilot"])[-1] == 5 and _mode_runs(flavour["ardupilot"])[-1] == 4
    # PX4: AUTO.LOITER -> AUTO.TAKEOFF -> AUTO.LOITER -> OFFBOARD -> AUTO.LOITER
    loiter, takeoff, offboard = 0x03040000, 0x02040000, 0x00060000
    assert _mode_runs(real["px4"]) == _mode_runs(flavour["px4"]) == [loiter, takeoff, loiter, offboard, loiter]


@pytest.mark.parametrize("ap", ["ardupilot", "px4"])
def test_heartbeat_base_mode_and_system_status_per_mode(real, flavour, ap):
    def pairs(traffic):
        # (custom_mode, armed) -> {(base_mode, system_status)}; the real boot status (1) aside
        out: dict = {}
        for _, m in traffic["HEARTBEAT"]:
            if m.system_status == 1:
                continue
            out.setdefault((m.custom_mode, bool(m.base_mode & 128)), set()).add((m.base_mode, m.system_status))
        return out
    r, f = pairs(real[ap]), pairs(flavour[ap])
    common = set(r) & set(f)
    assert len(common) >= 4
    for k in common:
        assert {b for b, _ in f[k]} == {b for b, _ in r[k]}, (ap, k, r[k], f[k])
        assert {s for _, s in f[k]} <= {s for _, s in r[k]} | {4}, (ap, k, r[k], f[k])


@pytest.mark.parametrize("ap", ["ardupilot", "px4"])
def test_extended_sys_state_landed_states_in_order(real, flavour, ap):
    seq = lambda t: runs(m.landed_state for _, m in t["EXTENDED_SYS_STATE"])  # noqa: E731
    # on the ground, taking off, in the air (the real ArduCopter then landed: the bug)
    assert seq(real[ap])[:3] == seq(flavour[ap])[:3] == [1, 3, 2]
    assert seq(flavour[ap])[-1] == 2


SENSOR_BITS = {"gyro": 0x1, "accel": 0x2, "mag": 0x4, "gps": 0x20, "ahrs": 0x200000, "prearm": 0x10000000}


def test_px4_sys_status_health_bits_the_product_reads(real, flavour):
    last = lambda t: t["SYS_STATUS"][-1][1]  # noqa: E731
    r, f = last(real["px4"]), last(flavour["px4"])
    for name, bit in SENSOR_BITS.items():
        assert bool(f.onboard_control_sensors_health & bit) == bool(r.onboard_control_sensors_health & bit), name


def test_px4_estimator_status_flags_and_ratios(real, flavour):
    def armed(t):
        t_arm = next(ts for ts, m in t["HEARTBEAT"] if m.base_mode & 128)
        return [m for ts, m in t["ESTIMATOR_STATUS"] if ts > t_arm + 1.05]
    r, f = armed(real["px4"]), armed(flavour["px4"])
    assert {m.flags for m in r} == {m.flags for m in f} == {895}     # no CONST_POS_MODE once armed
    for field in ("vel_ratio", "pos_horiz_ratio", "pos_vert_ratio", "mag_ratio", "pos_horiz_accuracy"):
        lo, hi = min(getattr(m, field) for m in r), max(getattr(m, field) for m in r)
        assert all(lo <= getattr(m, field) <= hi for m in f), field


def test_px4_estimator_flags_through_the_boot_and_the_arming(real, flavour):
    """EKF2 sets CONST_POS_MODE while the vehicle is at rest (vehicle_at_rest), so the real
    flags go 1023 -> 895 when it arms; the flavour's before its heading (flags without the
    horizontal bits) falls before the recording began (DIFFERENCES: no-heading phase)."""
    def seq(t):
        return runs(m.flags for _, m in t["ESTIMATOR_STATUS"])
    def armed_at(t):
        return next(ts for ts, m in t["HEARTBEAT"] if m.base_mode & 128)
    r, f = seq(real["px4"]), seq(flavour["px4"])
    assert r == [1023, 895] and f == [1 | 4 | 32 | 128, 1023, 895], (r, f)
    for t in (real["px4"], flavour["px4"]):
        first_895 = next(ts for ts, m in t["ESTIMATOR_STATUS"] if m.flags == 895)
        assert 0.0 <= first_895 - armed_at(t) <= 1.05   # ESTIMATOR_STATUS at 1 Hz
    assert "no-heading phase" in DIFFERENCES["px4"]


@pytest.mark.parametrize("ap", ["ardupilot", "px4"])
def test_gps_global_origin_is_sent_and_home_where_the_product_reads_it(real, flavour, ap):
    for traffic in (real[ap], flavour[ap]):
        o = traffic["GPS_GLOBAL_ORIGIN"][0][1]
        assert -900_000_000 <= o.latitude <= 900_000_000 and o.altitude != 0
    if ap == "px4":
        assert "HOME_POSITION" in real[ap] and "HOME_POSITION" in flavour[ap]
        assert 0.3 < rate_hz(flavour[ap]["HOME_POSITION"]) / rate_hz(real[ap]["HOME_POSITION"]) < 3.0
    else:
        assert "HOME_POSITION" in real[ap] and "HOME_POSITION" in DIFFERENCES[ap]


def test_ardupilot_boot_statustexts(real, flavour):
    def texts(t):
        return [(ts, m.text) for ts, m in t["STATUSTEXT"]]
    for traffic in (real["ardupilot"], flavour["ardupilot"]):
        tx = texts(traffic)
        using = next(ts for ts, s in tx if s == "EKF3 IMU0 is using GPS")
        origin = next(ts for ts, s in tx if s == "EKF3 IMU0 origin set")
        assert origin <= using + 1e-6   # (DIFFERENCES: origin-time)
        assert traffic["GPS_GLOBAL_ORIGIN"][0][0] <= using + 1.0
