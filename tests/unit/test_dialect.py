"""offboard.dialect: identify, mode encodings and the offboard parameter checks."""

import math

import pytest

from offboard.dialect import ARDUPILOT, PX4, by_name, identify

pytestmark = pytest.mark.unit


def test_identify_only_autopilots():
    assert identify(12) is PX4 and identify(3) is ARDUPILOT
    assert identify(8) is None and identify(0) is None  # MAV_AUTOPILOT_INVALID (a GCS), generic
    with pytest.raises(KeyError, match="px4, ardupilot"):
        by_name("inav")


def test_mode_round_trip_through_the_vehicle_side_names():
    for d in (PX4, ARDUPILOT):
        for generic, params in d.modes.items():
            p = d.set_mode_params(generic)
            custom = (int(p[1]) << 16) | (int(p[2]) << 24) if d is PX4 else int(p[1])
            assert d.mode_is(generic, d.mode_name(custom)), (d.name, generic)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_param_checks_never_raise_on_non_finite_values_and_fix_them(bad):
    for d in (PX4, ARDUPILOT):
        for chk in d.offboard_param_checks(0.5):
            assert chk.is_ok(bad) is False
            fixed = chk.fixed(bad)
            assert math.isfinite(fixed) and chk.is_ok(fixed)


def test_guid_options_keeps_the_users_other_bits():
    chk = ARDUPILOT.offboard_param_checks(0.5)[0]
    assert chk.name == "GUID_OPTIONS" and chk.fixed(1.0) == 9.0 and chk.is_ok(9.0) and not chk.is_ok(1.0)
