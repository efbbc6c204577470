"""The command envelope and the level-hold command: pure, never raise, always finite."""

from __future__ import annotations

import math

from offboard.types import Command, Observation

LEVEL_GAIN_1_S = 2.0  # attitude error (rad) -> rate (rad/s) for the level hold
WIRE_MARGIN = 1e-6    # relative; > float32 rounding (6e-8) so limits hold after encoding
TILT_RATE_TOL = 1e-9  # rad/s: d(cos tilt)/dt below this past the tilt limit is rounding, not tilting


_REAL = (int, float)
_isfinite = math.isfinite


def _finite(*xs: float) -> bool:
    """Every argument an int or float, neither NaN nor infinite (runs on every setpoint)."""
    for x in xs:
        if not (isinstance(x, _REAL) and _isfinite(x)):
            return False
    return True


def level_hold_command(obs: Observation | None, hover_norm: float, limits) -> Command:
    """Rates that bring roll and pitch to zero (small-angle P law on the body z tilt), no yaw
    rate, hover thrust. With a missing or non-finite attitude: zero rates."""
    t = obs.t_s if obs is not None and _finite(obs.t_s) else 0.0
    # inside the envelope by the wire margin, like the controller, so the gate passes it as is
    thrust = min(max(hover_norm if _finite(hover_norm) else 0.5, limits.thrust_min_norm + WIRE_MARGIN),
                 limits.thrust_max_norm - WIRE_MARGIN)
    rates = (0.0, 0.0, 0.0)
    if obs is not None and len(obs.q_wxyz) == 4 and _finite(*obs.q_wxyz):
        w, x, y, z = obs.q_wxyz
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if n > 1e-6:
            w, x, y, z = w / n, x / n, y / n, z / n
            # gravity direction in the body frame, R^T e3
            gb1, gb2 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x)
            # rolled right -> gb2 = sin(roll) > 0 -> roll back; nose up -> gb1 = -sin(pitch) < 0
            wx, wy = -LEVEL_GAIN_1_S * gb2, LEVEL_GAIN_1_S * gb1
            mr = limits.max_rate_rad_s * (1.0 - 2.0 * WIRE_MARGIN)  # rescaling may land one ulp above
            nn = math.hypot(wx, wy)
            if nn > mr:
                wx, wy = wx * mr / nn, wy * mr / nn
            rates = (wx, wy, 0.0)
    return Command(t, rates, thrust)


def command_in_envelope(cmd: Command, limits) -> bool:
    """True when every field is finite and inside the configured rate and thrust limits."""
    wx, wy, wz = cmd.rate_frd_rad_s
    if not _finite(wx, wy, wz, cmd.thrust_norm):
        return False
    return (math.hypot(wx, wy) <= limits.max_rate_rad_s + 1e-9
            and abs(wz) <= limits.max_yaw_rate_rad_s + 1e-9
            and limits.thrust_min_norm - 1e-12 <= cmd.thrust_norm <= limits.thrust_max_norm + 1e-12)


def clamp_to_envelope(cmd: Command, obs: Observation | None, limits, hover_norm: float) -> tuple[Command, bool]:
    """The last gate before the wire: returns (command inside the envelope, changed?).

    Non-finite -> the level-hold command. Roll/pitch rate norm and yaw rate clipped, thrust
    clipped to [thrust_min, thrust_max]; past max_tilt the rate component that tilts further is
    removed (same rule as the controller, applied again because this gate also guards
    hold commands and any future command source)."""
    try:
        # any failure here (not three components, not numbers) is the same verdict as below
        c0, c1, c2 = cmd.rate_frd_rad_s
        wx, wy, wz = float(c0), float(c1), float(c2)
        th = float(cmd.thrust_norm)
    except Exception:  # noqa: BLE001 - malformed command object
        return level_hold_command(obs, hover_norm, limits), True
    if not _finite(wx, wy, wz, th):
        return level_hold_command(obs, hover_norm, limits), True
    changed = False
    if obs is not None and len(obs.q_wxyz) == 4 and _finite(*obs.q_wxyz):
        w, x, y, z = obs.q_wxyz
        n2 = w * w + x * x + y * y + z * z
        if n2 > 1e-12:
            gb1, gb2 = 2.0 * (x * z - w * y) / n2, 2.0 * (y * z + w * x) / n2
            gb3 = 1.0 - 2.0 * (x * x + y * y) / n2
            if gb3 < math.cos(math.radians(limits.max_tilt_deg)):
                dcos = gb1 * wy - gb2 * wx  # d(cos tilt)/dt
                nn = gb1 * gb1 + gb2 * gb2
                # a tilting speed below TILT_RATE_TOL is rounding (the controller's own cut
                # leaves exactly zero, computed from R rather than from q)
                if dcos < -TILT_RATE_TOL and nn > 1e-12:
                    k = dcos / nn
                    wx, wy = wx + k * gb2, wy - k * gb1
                    changed = True
    # limits pulled in by WIRE_MARGIN so the float32 on the wire is still inside them
    mr = limits.max_rate_rad_s * (1.0 - WIRE_MARGIN)
    nxy = math.hypot(wx, wy)
    if nxy > mr:
        wx, wy, changed = wx * mr / nxy, wy * mr / nxy, True
    my = limits.max_yaw_rate_rad_s * (1.0 - WIRE_MARGIN)
    if abs(wz) > my:
        wz, changed = math.copysign(my, wz), True
    lo = limits.thrust_min_norm + WIRE_MARGIN
    hi = limits.thrust_max_norm - WIRE_MARGIN
    if th < lo or th > hi:
        th, changed = min(max(th, lo), hi), True
    if not changed:
        return cmd, False
    return Command(cmd.t_s, (wx, wy, wz), th), True
