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
