"""Each flavour's roll/pitch rate loop matches its recorded autopilot in frequency (issue 9 item 2):
the recorded sine sweep flown through the SITL over MAVLink in lockstep, analysed by the same
sine fit as the recording, gain within 0.1 and phase within 5 deg at every frequency."""

import math

import numpy as np
import pytest

from sitl import calibration_sweep as cs
from sitl.vehicle import AxisLoop

# ../shared/sysid/README.md, "Frequency response of the rate loop": (gain, phase deg) per f
README = {
    ("px4", 0): [(1.03, -15.9), (1.04, -33.2), (1.01, -52.8), (0.94, -71.7), (0.74, -103.6), (0.55, -135.3), (0.28, -174.3)],
    ("px4", 1): [(1.04, -15.9), (1.03, -34.7), (1.00, -52.7), (0.93, -71.8), (0.72, -107.1), (0.52, -134.3), (0.25, -168.6)],
    ("ardupilot", 0): [(1.03, -6.9), (1.03, -15.9), (1.01, -25.5), (0.98, -32.8), (0.91, -47.2), (0.85, -60.4), (0.78, -87.0)],
    ("ardupilot", 1): [(1.03, -6.9), (1.03, -16.0), (1.01, -25.0), (0.98, -33.5), (0.90, -47.8), (0.78, -58.6), (0.78, -86.8)],
}


@pytest.mark.unit
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_analysis_reproduces_the_recorded_table(autopilot):
    rec = cs.load_sweep(autopilot)
    # our client flies the recorded schedule: same excitations, lengths and 0.8 s gaps
    assert [(e["axis"], e["f_hz"], e["n"]) for e in rec["events"]] == \
        [(e["axis"], e["f_hz"], e["n"]) for e in cs.schedule()]
    starts = [e["t_start_s"] for e in rec["events"]]
    gaps = [b - a - e["n"] / cs.SETPOINT_HZ for a, b, e in zip(starts, starts[1:], rec["events"])]
    assert all(abs(g - cs.GAP_S) < 0.08 for g in gaps), gaps
    rows = cs.analyse(rec)
    assert [(r["axis"], r["f_hz"]) for r in rows] == [(a, f) for a in (0, 1) for f in cs.FREQS_HZ]
    for r in rows:
        g, ph = README[(autopilot, r["axis"])][cs.FREQS_HZ.index(r["f_hz"])]
        assert abs(r["gain"] - g) <= 0.005 + 1e-9 and abs(r["phase_deg"] - ph) <= 0.05 + 1e-9, r


@pytest.mark.unit
def test_analysis_recovers_a_known_delay_and_gain():
    """A synthetic record: measured = 0.8 x the sent setpoint 50 ms later, plus offset and noise."""
    rng = np.random.default_rng(0)
    events, sent, att, t = [], [], [], 0.0
    for f in (1.0, 4.0):
        events.append({"axis": 1, "f_hz": f, "amp": 0.4, "t_start_s": t, "n": cs.n_setpoints(f)})
        for i in range(cs.n_setpoints(f)):
            u = 0.4 * math.sin(2 * math.pi * f * i / 100) + 0.02
            sent.append([t + i / 100, 0.0, u, 0.0, 0.5])
        for k in range(int(cs.n_setpoints(f) * 2.5)):
            tk = t + k / 250
            y = 0.8 * 0.4 * math.sin(2 * math.pi * f * (tk - t - 0.05)) + 0.1 + rng.normal(0, 0.02)
            att.append([tk, 0.0, y, 0.0, 0.0, 0.0])
        t += cs.n_setpoints(f) / 100 + cs.GAP_S
    for r in cs.analyse({"events": events, "sent": sent, "attitude": att}):
        assert abs(r["gain"] - 0.8) < 0.01 and abs(r["delay_s"] - 0.05) < 0.002, r


def _check(autopilot: str, rows: list[dict]) -> None:
    bad = [(("roll", "pitch")[r["axis"]], r["f_hz"], round(r["d_gain"], 3), round(r["d_phase"], 1))
           for r in rows if not r["ok"]]
    assert not bad, f"{autopilot}: outside gain 0.1 / phase 5 deg: {bad}\n" + cs.table({autopilot: rows})


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_sweep_through_the_sitl_matches_the_recording(autopilot):
    recorded = cs.analyse(cs.load_sweep(autopilot))
    rows = cs.compare(recorded, cs.analyse(cs.fly_sweep(autopilot, seed=0)))
    assert len(rows) == 14
    _check(autopilot, rows)


@pytest.mark.lockstep
def test_the_sweep_catches_the_old_px4_roll_resonance():
    """The pre-calibration PX4 roll loop (gain 1.28 at 3 Hz, README) must fail this comparison."""
    old_roll = AxisLoop(kp_1_s=27.15, ki_1_s2=3.615, tau_motor_s=0.0494, acc_max_rad_s2=25.15, k_att_1_s=6.5)
    events = cs.schedule((1.5, 3.0), axes=(0,))
    recorded = [r for r in cs.analyse(cs.load_sweep("px4")) if r["axis"] == 0]
    rows = cs.compare(recorded, cs.analyse(cs.fly_sweep("px4", seed=0, events=events, roll=old_roll,
                                                        setpoint_delay_s=0.02)))
    at3 = next(r for r in rows if r["f_hz"] == 3.0)
    assert at3["gain"] > 1.2 and not at3["ok"]
    assert next(r for r in rows if r["f_hz"] == 1.5)["d_phase"] > 10.0   # too little lag
