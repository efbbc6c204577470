"""The contract between the product's dialect (offboard.dialect) and the SITL's own, independent
description of each autopilot: where they disagree, one of them is wrong about the autopilot."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from offboard import dialect as d
from sitl.ardupilot import ArduPilotAutopilot
from sitl.endpoint import ID_MSG
from sitl.protocol import MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32
from sitl.server import SimVehicle

pytestmark = pytest.mark.lockstep
PAIRS = [(d.PX4, "px4"), (d.ARDUPILOT, "ardupilot")]


@pytest.mark.parametrize("dia, name", PAIRS)
def test_identity_streams_and_capabilities_agree(dia, name):
    ap = SimVehicle(name).ap
    assert ap.MAV_AUTOPILOT == dia.mav_autopilot
    assert ap.INTERVAL_P3_MUST_BE_ZERO == dia.interval_p3_must_be_zero
    assert bool(ap.CAPABILITIES & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE) == dia.param_bytewise
    assert ID_MSG[dia.truth_msg] in ap.STREAMS and ID_MSG[dia.imu_msg] in ap.STREAMS


@pytest.mark.parametrize("dia, name", PAIRS)
def test_every_generic_mode_the_dialect_commands_lands_in_a_mode_it_recognises(dia, name):
    ap = SimVehicle(name, boot_position_delay_s=0.0).ap
    for generic in dia.modes:
        p = dia.set_mode_params(generic)
        mode = ap.mode_from_custom(int(p[1]), int(p[2]) if len(p) > 2 else 0)
        assert mode is not None, generic
        assert dia.mode_is(generic, mode), (generic, mode)
        ap.mode = mode                                  # the heartbeat encoding decodes back
        assert dia.mode_name(ap.custom_mode()) == mode


@pytest.mark.parametrize("dia, name", PAIRS)
def test_parameter_names_and_types_agree(dia, name):
    params = SimVehicle(name).ap.params
    for pname in (dia.hover_param, dia.offboard_loss_param, *([dia.takeoff_alt_param] if dia.takeoff_alt_param else [])):
        assert params[pname].ptype == MAV_PARAM_TYPE_REAL32, pname
    for pname in dia.int_params & set(params):
        assert params[pname].ptype == MAV_PARAM_TYPE_INT32, pname
    assert dia.param_type(dia.offboard_loss_param) == params[dia.offboard_loss_param].ptype


def test_ardupilot_handback_modes_hold_without_rc_and_loiter_would_not():
    assert d.ARDUPILOT.handback_modes(False) == ("brake", "hold")
    assert "LOITER" in ArduPilotAutopilot.PILOT_THROTTLE_MODES      # descends with no RC
    for generic in d.ARDUPILOT.handback_modes(False):
        for mode in d.ARDUPILOT.mode_names[generic]:
            assert mode not in ArduPilotAutopilot.PILOT_THROTTLE_MODES



def _airborne(name: str):
    """A SITL vehicle of `name` hovering 3 m up after its own takeoff, and its encoder."""
    sim = SimVehicle(name, boot_position_delay_s=0.0, params={"MIS_TAKEOFF_ALT": 3.0} if name == "px4" else None)
    enc = mav.MAVLink(None, 255, 190)
    nan = float("nan")

    def cmd(command, *p):
        sim.receive(mav.MAVLink_command_long_message(1, 1, command, 0, *p, *[0.0] * (7 - len(p))).pack(enc))
    sim.advance(0.3)
    cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4, 3) if name == "px4" else cmd(mav.MAV_CMD_DO_SET_MODE, 1, 4)
    cmd(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    if name == "px4":
        cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan)
    else:
        cmd(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0)
    for _ in range(200):
        sim.advance(0.05)
        if any("takeoff complete" in e for _, e in sim.events):
            break
    sim.advance(0.5)
    return sim, enc, cmd


@pytest.mark.parametrize("dia, name", PAIRS)
def test_generic_guided_is_where_the_sitl_flies_position_targets(dia, name):
    """"guided" (the baselines' servo mode) lands in a mode whose SET_POSITION_TARGET_LOCAL_NED
    the SITL flies: a velocity target sent there moves the vehicle that way; ArduPilot's
    attitude-target mode (generic offboard) ignores the same target."""
    from offboard.baselines.setpoints import VelocitySetpoint, position_target_fields

    f = position_target_fields(VelocitySetpoint(0.0, (1.0, 0.0, 0.0), 0.0))

    def fly(generic):
        sim, enc, cmd = _airborne(name)

        def target():
            sim.receive(mav.MAVLink_set_position_target_local_ned_message(
                sim._ms(), 1, 1, f["coordinate_frame"], f["type_mask"], f["x"], f["y"], f["z"], f["vx"], f["vy"],
                f["vz"], f["afx"], f["afy"], f["afz"], f["yaw"], f["yaw_rate"]).pack(enc))
        for _ in range(24 if name == "px4" else 0):   # PX4 wants the offboard signal before OFFBOARD
            target()
            sim.advance(0.05)
        cmd(mav.MAV_CMD_DO_SET_MODE, *dia.set_mode_params(generic))
        sim.advance(0.05)
        mode, n0 = sim.mode_name, sim.truth.pos_ned_m[0]
        for _ in range(40):
            target()
            sim.advance(0.05)
        return mode, sim.truth.pos_ned_m[0] - n0

    mode, moved = fly("guided")
    assert dia.mode_is("guided", mode), mode
    assert moved > 0.5, moved                # 2 s at up to 1 m/s north
    if name == "ardupilot":
        mode, moved = fly("offboard")
        assert mode == "GUIDED_NOGPS" and abs(moved) < 0.2, (mode, moved)
