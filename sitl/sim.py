"""`SimVehicle`: the vehicle, its emulated autopilot and its MAVLink endpoint, in lockstep.

    sim = SimVehicle(autopilot="px4" | "ardupilot", seed=0, start_pos_ned_m=(1.5, -1.0, 0.0),
                     hover_error=0.0, **overrides)
    sim.receive(data: bytes) -> None   # MAVLink v1/v2 bytes, any fragmentation, garbage dropped
    sim.advance(dt_s: float) -> bytes  # step 1 kHz physics + autopilot by dt_s, return emitted bytes

Time is integer microseconds of simulated time since boot; physics runs every 1 ms, the
autopilot's logic and position control every 10 ms, streams when due. Same seed + same input
bytes + same advance steps -> the same output bytes.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Any

from offboard.types import Quat, Vec3
from sitl.autopilot import make_autopilot
from sitl.endpoint import MavEndpoint
from sitl.flavours import flavour
from sitl.messages import Telemetry
from sitl.options import SimOptions
from sitl.vehicle import PHYSICS_DT_S, Vehicle

PHYSICS_DT_US = int(round(PHYSICS_DT_S * 1e6))
AP_TICK_US = 10_000          # the autopilot's own logic and position control run at 100 Hz


@dataclass(frozen=True, slots=True)
class Truth:
    """Ground truth (not what telemetry says): NED position (m), NED velocity (m/s),
    attitude body FRD -> NED (w, x, y, z), body rates FRD (rad/s)."""

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: Quat
    rate_frd_rad_s: Vec3


class SimVehicle:
    """Vehicle + emulated autopilot + MAVLink endpoint, stepped in lockstep by `advance`.

    overrides: fields of `sitl.vehicle.VehicleParams` (e.g. gust_std_m_s=0.5,
    gyro_noise_std_rad_s=(0, 0, 0), pos_wander_std_m=(0, 0) for an estimate equal to truth);
    `params={...}` sets autopilot parameters at boot; `system_id` (default 1); rc_present,
    boot_position_delay_s, signing_key, foreign_heartbeat, hold_fault, estimate_errors, gps: see
    `sitl.options.SimOptions`.
    Unknown names raise ValueError.
    """

    # advance() returns whole, valid MAVLink packets only (never a fragment or garbage): a
    # lockstep wire-fault filter may pass them on untouched while no fault is on
    EMITS_WHOLE_PACKETS = True

    def __init__(self, autopilot: str = "px4", seed: int = 0,
                 start_pos_ned_m: Vec3 = (1.5, -1.0, 0.0), hover_error: float = 0.0,
                 params: dict[str, float] | None = None, system_id: int = 1,
                 rc_present: bool = False, boot_position_delay_s: float | None = None,
                 signing_key: bytes | None = None, foreign_heartbeat: tuple[int, int] | None = None,
                 hold_fault: str | None = None, estimate_errors: str = SimOptions.estimate_errors, gps: bool = True,
                 **overrides: Any):
        fl = flavour(autopilot)
        opts = SimOptions(rc_present, boot_position_delay_s,
                          bytes(signing_key) if signing_key is not None else None,
                          tuple(foreign_heartbeat) if foreign_heartbeat is not None else None,
                          hold_fault, estimate_errors, gps)
        if not math.isfinite(hover_error) or hover_error <= -0.5 or hover_error >= 1.0:
            raise ValueError(f"hover_error must be in (-0.5, 1.0), got {hover_error!r}")
        self.autopilot = autopilot
        self.seed = seed
        vp = fl.vehicle.with_overrides(**overrides)
        rng = random.Random(seed)
        self.vehicle = Vehicle(vp, seed=rng.randrange(1 << 30), pos_ned_m=tuple(start_pos_ned_m),
                               hover_error=hover_error)
        noise = random.Random(rng.randrange(1 << 30))
        self.ap = make_autopilot(autopilot, self.vehicle, random.Random(rng.randrange(1 << 30)),
                                 system_id, params, opts)
        self._t_us = 0
        self._target_us = 0
        self._next_tick_us = AP_TICK_US
        self.telemetry = Telemetry(self.vehicle, self.ap, noise, seed)
        self.endpoint = MavEndpoint(self.ap, self.telemetry, lambda: self._t_us, opts)

    # --- public state -----------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Simulated time since boot (s)."""
        return self._t_us * 1e-6

    @property
    def truth(self) -> Truth:
        # read per control tick (twice or more): the body's views built from x directly
        x = self.vehicle.body.x
        return Truth((x[0], x[1], x[2]), (x[3], x[4], x[5]), (x[6], x[7], x[8], x[9]), (x[10], x[11], x[12]))

    @property
    def crashed(self) -> bool:
        return self.vehicle.crashed

    @property
    def landed(self) -> bool:
        return self.vehicle.on_ground

    @property
    def mode_name(self) -> str:
        return self.ap.mode

    @property
    def armed(self) -> bool:
        return self.ap.armed

    @property
    def events(self) -> list[tuple[float, str]]:
        return self.ap.events

    @property
    def params(self) -> dict[str, float]:
        """Current autopilot parameters (name -> value)."""
        return {k: p.value for k, p in self.ap.params.items()}

    @property
    def rx_count(self) -> int:
        """Messages received and handled."""
        return self.endpoint.rx_count

    @property
    def rx_dropped(self) -> int:
        """Garbage, unknown messages and messages whose handling failed."""
        return self.endpoint.rx_dropped

    @property
    def tx_count(self) -> int:
        """Messages emitted."""
        return self.endpoint.tx_count

    def _ms(self) -> int:
        """time_boot_ms of now (uint32), for clients that stamp their own messages."""
        return (self._t_us // 1000) & 0xFFFFFFFF

    def pilot_set_mode(self, name: str) -> None:
        """RC stand-in: flip the mode switch, e.g. 'POSCTL', 'LOITER', 'ALT_HOLD'."""
        self.ap.t_s = self.t_s
        self.ap.pilot_set_mode(name)
        self.endpoint.rc_connected()
        self.endpoint.flush_outbox()

    # --- input ------------------------------------------------------------------------------
    def receive(self, data: bytes) -> None:
        """Feed MAVLink bytes from a client; handled now, replies returned by the next advance."""
        self.ap.t_s = self.t_s
        self.endpoint.receive(data)

    # --- time -------------------------------------------------------------------------------
    def advance(self, dt_s: float) -> bytes:
        """Step physics (1 kHz) and the autopilot (100 Hz) by dt_s; return the bytes emitted."""
        if dt_s > 0.0 and math.isfinite(dt_s):
            self._target_us += int(round(dt_s * 1e6))
        veh = self.vehicle
        ap = self.ap
        ep = self.endpoint
        streams = ep.streams
        step = veh.step
        nxt = streams.next_any_us
        target = self._target_us
        # The physics steps between two events (autopilot tick, a stream due) run back to back
        # with no event check in between: nothing else touches the vehicle there, so this is
        # the same as checking both events after every step (tests/sitl/test_dynamics_vehicle.py).
        while self._t_us + PHYSICS_DT_US <= target:
            t = self._t_us
            ev = self._next_tick_us if self._next_tick_us < nxt else nxt
            n = (target - t) // PHYSICS_DT_US
            k = -((t - ev) // PHYSICS_DT_US)     # steps until t >= ev (ceil), at least 1
            if k < n:
                n = k if k > 1 else 1
            for _ in range(n):
                step()
            t += n * PHYSICS_DT_US
            self._t_us = t
            if t >= self._next_tick_us:
                self._next_tick_us += AP_TICK_US
                ap.t_s = t * 1e-6
                veh.update_env(AP_TICK_US * 1e-6)
                ap.tick(AP_TICK_US * 1e-6)
                if ap.outbox:
                    ep.flush_outbox()
            if t >= nxt:
                ep.send_due(t)
                nxt = streams.next_any_us
        return ep.take_output()
