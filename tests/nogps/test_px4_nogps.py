"""PX4 1.18 without GNSS, as its commander and EKF2 sources give it (docs/no-gps.md): OFFBOARD
with body rates needs no position, the position modes cannot run, LOCAL_POSITION_NED still comes
(EKF2 without aiding: the flavour holds north/east, the height is its own), and an offboard loss
descends. Then the product's flight on it, judged by the simulator's truth."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from offboard.config import load_config
from offboard.runtime.machine import MissionParams
from sitl.camera import SimCamera
from sitl.harness.lockstep import fly_lockstep
from sitl.server import SimVehicle
from tests.sitl.helpers import Client, height

pytestmark = pytest.mark.lockstep
ACC, TEMP_REJ = 0, 1
CFG = load_config(None, autopilot="px4")


def _client() -> Client:
    c = Client(SimVehicle("px4", gps=False))
    for mid in (mav.MAVLINK_MSG_ID_GPS_RAW_INT, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_HOME_POSITION):
        assert c.cmd(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 100000) == ACC
    return c


def test_offboard_rates_arm_and_fly_without_gnss_while_the_position_modes_refuse():
    c = _client()
    c.run(6.0)
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == TEMP_REJ        # Hold needs a position
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4, 3) == TEMP_REJ           # AUTO.LOITER
    assert "Switching to Hold is currently not available" in [m.text for m in c.msgs if m.get_type() == "STATUSTEXT"]
    assert c.cmd(mav.MAV_CMD_DO_SET_MODE, 1, 6) == ACC                   # OFFBOARD, disarmed
    c.stream(1.2, thrust=0.3)
    assert c.cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACC
    c.stream(1.5, thrust=0.62)
    assert height(c.sim) > 0.5
    lp = c.last("LOCAL_POSITION_NED")
    assert (lp.x, lp.y, lp.vx, lp.vy) == (1.5, -1.0, 0.0, 0.0)           # the flavour's: held at boot
    assert -lp.z == pytest.approx(height(c.sim), abs=0.3)                # the height is its own
    for name in ("GPS_RAW_INT", "GLOBAL_POSITION_INT", "HOME_POSITION", "GPS_GLOBAL_ORIGIN"):
        assert c.last(name) is None, name
    flags = c.last("ESTIMATOR_STATUS").flags
    assert not flags & (mav.ESTIMATOR_POS_HORIZ_REL | mav.ESTIMATOR_POS_HORIZ_ABS)
    c.run(2.0)                                                           # the stream stops: failsafe
    assert c.sim.mode_name == "AUTO.LAND"                                # Descend, shown as Land
    c.run(20.0)
    assert c.sim.landed


def test_the_product_flies_px4_without_gnss_and_hands_back_to_its_descent():
    sim = SimVehicle("px4", seed=1, start_pos_ned_m=(-1.0, 1.2, 0.0), gps=False)
    cam = SimCamera(CFG.target.points_m, CFG.camera.mount_rpy_deg, CFG.camera.fov_deg, CFG.camera.noise_rad, seed=1)
    res = fly_lockstep(sim, CFG, MissionParams(takeoff_alt_m=3.0, servo_duration_s=30.0), autopilot="px4",
                       bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), max_time_s=90.0, linger_s=6.0)
    s = res.summary
    assert s["outcome"] == "converged" and s["position_source"] == "sim-truth"
    assert s["final_error_m"] < 0.10
    assert res.mission.link.no_position and "on thrust" in s["transitions"][3]["reason"]
    assert sim.mode_name == "AUTO.LAND" and s["handback_mode"] == "AUTO.LAND"
    assert any("OFFBOARD -> AUTO.LAND (commanded)" in e for _, e in sim.events)
    assert not any("RTL" in e for _, e in sim.events)
    assert math.isfinite(s["hover_thrust_norm"]) and s["hover_source"] == "measured in the climb on thrust"
