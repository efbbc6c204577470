"""Calibrated defaults of the two autopilot flavours.

Roll and pitch (setpoint delay, PID, motor lag, input time constant, slew) were fitted to the
recorded sine sweeps AND rate steps together (sitl/data/sysid/*-sweep.json.gz and *.json.gz,
tools/calibrate_fit_sweep.py; method and tables in sitl/CALIBRATION.md) and are checked by
tools/calibrate_sweep.py + tests/sitl/test_frequency_response.py (gain within 0.1, phase within
5 deg, 0.5-6 Hz) and tools/calibrate.py + tests/sitl/test_calibration.py (step figures). Yaw,
thrust and noise are the step fit's (tools/calibrate_fit.py). The thrust exponent comes from the
recorded +-0.08 thrust steps: secant gain ~= p g / h_true.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.vehicle import AxisLoop, VehicleParams

# Recorded PX4 1.18 SIH (airframe 10040) behaviour
PX4_VEHICLE = VehicleParams(
    hover_throttle=0.4759,           # recorded hover_trim; MPC_THR_HOVER says 0.50
    thrust_exponent=0.945,           # 19.5 m/s^2 per unit near hover vs g/h = 20.6
    tau_thrust_s=0.03,
    # ~95 ms of phase delay at 0.5-2 Hz, roll = pitch, no resonance: 10 ms of link + a PI loop
    # on a 31 ms motor lag with a 4-5 ms input filter; the integrator gives the 1.03-1.09 gain
    # below 1 Hz that the steps' 15-34 % overshoot needs (the real gyro noise adds ~0.1 to it)
    setpoint_delay_s=0.0100,
    roll=AxisLoop(kp_1_s=14.58, ki_1_s2=20.72, kd=0.02288, tau_motor_s=0.0308, input_tc_s=0.005142,
                  acc_max_rad_s2=25.15, k_att_1_s=6.5),
    pitch=AxisLoop(kp_1_s=13.57, ki_1_s2=14.84, kd=0.01294, tau_motor_s=0.03076, input_tc_s=0.004111,
                   acc_max_rad_s2=16.47, k_att_1_s=6.5),
    yaw=AxisLoop(kp_1_s=2.253, ki_1_s2=0.9353, tau_motor_s=0.0847, acc_max_rad_s2=3.576, k_att_1_s=2.8),
    gyro_noise_std_rad_s=(0.0989, 0.0369, 0.0147),   # ATTITUDE rates at hover
    accel_noise_std_m_s2=(0.328, 1.155, 0.978),      # HIGHRES_IMU at hover
    pos_wander_std_m=(0.3, 0.065),                   # +-0.6 m / +-0.13 m over 20 s of loiter
    pos_wander_tau_s=4.0,
)

# Recorded ArduCopter 4.7-dev SITL (quad +) behaviour
ARDUPILOT_VEHICLE = VehicleParams(
    hover_throttle=0.3651,           # recorded hover_trim; MOT_THST_HOVER says 0.39
    thrust_exponent=0.976,           # 26.2 m/s^2 per unit near hover vs g/h = 26.9
    tau_thrust_s=0.02,
    # ~45 ms: ArduPilot's input shaping (a 25-32 ms time constant, roll also its 16 rad/s^2
    # acceleration limit; ATC_ACCEL_R_MAX defaults to 19) in front of a fast rate loop; k_att
    # kept from the step fit (it also serves the flavour's own angle modes)
    setpoint_delay_s=0.0020,
    roll=AxisLoop(kp_1_s=76.67, ki_1_s2=3.565, tau_motor_s=0.009765, input_tc_s=0.02492, slew_rad_s2=16.41,
                  acc_max_rad_s2=104.8, k_att_1_s=2.489),
    pitch=AxisLoop(kp_1_s=114.2, ki_1_s2=0.01917, tau_motor_s=0.01564, input_tc_s=0.03225, slew_rad_s2=402.0,
                   acc_max_rad_s2=103.8, k_att_1_s=2.258),
    yaw=AxisLoop(kp_1_s=5.523, tau_motor_s=0.0314, acc_max_rad_s2=17.46, k_att_1_s=2.330, slew_rad_s2=2.947),
    gyro_noise_std_rad_s=(0.0009, 0.0019, 0.0004),
    accel_noise_std_m_s2=(0.0008, 0.0006, 0.0027),
    pos_wander_std_m=(0.02, 0.01),
    pos_wander_tau_s=4.0,
)


@dataclass(frozen=True)
class Flavour:
    """Physical defaults and wire identity of one emulated autopilot."""

    name: str
    vehicle: VehicleParams
    hover_param: float            # the autopilot's reported hover parameter
    recorded_hover_trim: float


FLAVOURS = {
    "px4": Flavour("px4", PX4_VEHICLE, hover_param=0.5, recorded_hover_trim=0.4759),
    "ardupilot": Flavour("ardupilot", ARDUPILOT_VEHICLE, hover_param=0.39, recorded_hover_trim=0.3651),
}


def flavour(name: str) -> Flavour:
    """The Flavour called 'px4' or 'ardupilot' (ValueError otherwise)."""
    try:
        return FLAVOURS[name]
    except KeyError:
        raise ValueError(f"unknown autopilot flavour {name!r}; choose 'px4' or 'ardupilot'") from None


assert all(math.isfinite(f.hover_param) for f in FLAVOURS.values())
