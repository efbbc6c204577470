"""The product flies the ArduPilot flavour without a GPS, in lockstep: it arms in GUIDED_NOGPS,
climbs on thrust with the baro height, servos over the pad on the law's own velocity estimate
and hands back to LAND, with no position message on the wire (decoded here by pymavlink, apart
from the link's own counter) and within 10 cm of the goal by the simulator's truth."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from offboard.config import load_config
from offboard.runtime.machine import MissionParams
from sitl.camera import SimCamera
from sitl.harness.lockstep import fly_lockstep
from sitl.harness.missions import fly_landing
from sitl.server import SimVehicle

pytestmark = pytest.mark.lockstep
CFG = load_config(None, autopilot="ardupilot")
POSITION_TYPES = {"LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ODOMETRY", "GPS_GLOBAL_ORIGIN", "HOME_POSITION"}


class WireWatch:
    """The SimVehicle, with every message it sends decoded: their types, and the modes it flew
    in with the true position at each mode change."""

    EMITS_WHOLE_PACKETS = True

    def __init__(self, sim: SimVehicle):
        self.sim = sim
        self.types: dict[str, int] = {}
        self.modes: list[tuple[str, tuple]] = []
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True

    def advance(self, dt_s: float) -> bytes:
        out = self.sim.advance(dt_s)
        for m in self._parser.parse_buffer(out) or []:
            self.types[m.get_type()] = self.types.get(m.get_type(), 0) + 1
        if not self.modes or self.modes[-1][0] != self.sim.mode_name:
            self.modes.append((self.sim.mode_name, self.sim.truth.pos_ned_m))
        return out

    def __getattr__(self, name):
        return getattr(self.sim, name)


def _fly(start=(1.5, -1.0, -3.0), hover_error=0.0, gps=False, seed=0):
    sim = SimVehicle("ardupilot", seed=seed, start_pos_ned_m=(start[0], start[1], 0.0), hover_error=hover_error,
                     gps=gps, **({} if not gps else {"boot_position_delay_s": 2.0}))
    veh = WireWatch(sim)
    cam = SimCamera(CFG.target.points_m, CFG.camera.mount_rpy_deg, CFG.camera.fov_deg, CFG.camera.noise_rad, seed=seed)
    params = MissionParams(takeoff_alt_m=-start[2], servo_duration_s=30.0)
    res = fly_lockstep(veh, CFG, params, autopilot="ardupilot",
                       bearings=lambda tr: cam.observe(tr.pos_ned_m, tr.q_wxyz), max_time_s=90.0)
    return res, veh


@pytest.mark.parametrize("start,hover_error", [((1.5, -1.0, -3.0), 0.0), ((-1.2, 0.8, -2.5), 0.1),
                                               ((0.8, 1.3, -3.5), -0.1)])
def test_no_gps_takes_off_on_thrust_servos_by_truth_with_no_position_message(start, hover_error):
    res, veh = _fly(start, hover_error)
    s = res.summary
    assert s["position_messages"] == 0                                  # the link's counter
    assert not POSITION_TYPES & set(veh.types)                          # and the wire, decoded
    assert veh.types.get("AHRS2", 0) > 100 and veh.types.get("GPS_RAW_INT", 0) > 0
    assert s["outcome"] == "converged" and s["position_source"] == "sim-truth"
    modes = [m for m, _ in veh.modes]
    assert modes[:2] == ["STABILIZE", "GUIDED_NOGPS"] and modes[-1] == "LAND" and "GUIDED" not in modes
    # the servo's end, by the simulator's truth: where it was when the hand-back switched to LAND
    at_handback = dict(veh.modes)["LAND"]
    goal = tuple(CFG.desired.position_m)
    assert math.dist(at_handback, goal) < 0.10
    assert s["final_error_m"] < 0.10
    takeoff = [t for t in s["transitions"] if t["from"] == "takeoff"][0]
    assert "on thrust" in takeoff["reason"]
    assert s["estimate_error_m"] is None                                # no autopilot position to judge


def test_truth_on_the_link_is_relative_to_where_it_armed():
    res, veh = _fly()
    link = res.mission.link
    assert link.no_position and link.truth is not None
    start = (1.5, -1.0, 0.0)
    want = tuple(a - b for a, b in zip(veh.sim.truth.pos_ned_m, start))
    assert math.dist(link.truth.pos_ned_m, want) < 0.05     # SIM_STATE about the arming point


def test_with_gps_the_position_messages_are_counted():
    res, veh = _fly(gps=True)
    assert res.summary["position_messages"] > 0
    assert res.summary["position_messages"] <= sum(veh.types.get(t, 0) for t in
                                                    ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ODOMETRY"))
    assert not res.mission.link.no_position and res.summary["outcome"] == "converged"


@pytest.mark.parametrize("start,hover_error", [((1.5, -1.0, -3.0), 0.0), ((-1.2, 0.8, -2.5), 0.1)])
def test_no_gps_lands_on_the_pad_by_truth_with_no_position_message(start, hover_error):
    s = fly_landing(load_config(autopilot="ardupilot"), "ardupilot", start, hover_error=hover_error, gps=False)
    assert s["position_messages"] == 0
    assert s["outcome"] == "landed", s["message"]
    assert s["touchdown_error_m"] < 0.10                                # issue 21: within 10 cm, by truth
    assert s["touchdown_speed_m_s"] < 0.5 and s["bounced"] is False and s["disarmed"] is True
