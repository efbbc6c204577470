"""Public testing API: the product's own link to an in-memory simulated autopilot, in lockstep.

For unit tests of code that talks to a vehicle through `offboard.link.base.VehicleLink`
(yours or ours), without sockets, threads or the wall clock:

    from sitl.harness.testing import SimBench

    bench = SimBench("px4")                     # or "ardupilot"; connected, telemetry flowing
    link = bench.link                           # the product's PymavlinkLink (a VehicleLink)
    pend = link.set_mode("takeoff", bench.now_s)
    bench.wait(pend)                            # advances simulated time until the ACK
    bench.run_until(lambda: link.mode_is("takeoff"), timeout_s=2.0)
    bench.set_mode("hold", bench.now_s)         # the bench is a VehicleLink too (delegates)
    with bench.fault("link-loss"):              # wire faults: link-loss, telemetry-loss, nan-telemetry
        bench.advance(1.0)

What is behind the link: `sitl.server.SimVehicle`, the SITL's emulation of PX4 1.18 or
ArduCopter 4.7 (modes, arming rules, parameters, failsafes, streams on request) flying a
calibrated rigid body; the bytes go through `offboard.link.transport.MemoryTransport` and
`offboard.link.faults.WireFaults`. The only clock is the simulated one: `now_s` is the
vehicle's time since boot (s), passed to every link call, so a test is deterministic (same
seed and same calls -> the same bytes) and runs far faster than real time.

With the package installed, pytest loads the fixtures of `sitl.harness.pytest_plugin`
(`px4_link`, `ardupilot_link`, `sim_vehicle`, `vehicle_factory`): see that module.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from typing import Any

from offboard.link.faults import WireFaults
from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import MemoryTransport
from offboard.types import Observation, Vec3
from sitl.server import SimVehicle

AUTOPILOTS = ("px4", "ardupilot")
FAULTS = ("link-loss", "telemetry-loss", "nan-telemetry")
STEP_S = 0.01  # the lockstep tick (s): the runtime's 100 Hz control rate


class SimBench:
    """One simulated vehicle and the product's link to it, advanced in lockstep.

    A SimBench is itself a `VehicleLink`: every attribute it does not define (poll,
    send_setpoint, set_mode, arm, takeoff, mode_is, armed, info, stats, params, ...) is the
    product link's (`self.link`), so it can be handed to code that expects a link while the
    test keeps the clock (`advance`, `run_until`, `wait`) and the faults (`fault`, `set_fault`).

    autopilot: "px4" or "ardupilot". seed: the vehicle's noise and estimate drift.
    start_pos_ned_m: where it stands on the ground (local NED about the EKF origin, m).
    hover_error: the true hover throttle differs from the reported parameter by this fraction.
    params: autopilot parameters at boot (e.g. {"COM_OF_LOSS_T": 1.0}).
    link_kwargs: passed to `PymavlinkLink` (e.g. vel_max_age_s, offboard_loss_timeout_s).
    signing_key: 32-byte MAVLink 2 key for both ends (the link signs, the vehicle verifies and
    ignores unsigned commands); vehicle_key / link_key set one end alone (a mismatch test).
    connect: advance until the link identified the autopilot, request telemetry at
    telemetry_hz and advance until the first observation arrived (see `connect`).
    vehicle_overrides: `sitl.vehicle.VehicleParams` fields (e.g. gust_std_m_s=0.5).
    """

    def __init__(self, autopilot: str = "px4", *, seed: int = 0,
                 start_pos_ned_m: Vec3 = (0.0, 0.0, 0.0), hover_error: float = 0.0,
                 params: dict[str, float] | None = None, link_kwargs: dict[str, Any] | None = None,
                 connect: bool = True, telemetry_hz: float = 50.0, signing_key: bytes | None = None,
                 vehicle_key: bytes | None = None, link_key: bytes | None = None, **vehicle_overrides: Any):
        if autopilot not in AUTOPILOTS:
            raise ValueError(f"autopilot must be one of {', '.join(AUTOPILOTS)}, got {autopilot!r}")
        self.autopilot = autopilot
        vehicle_key = vehicle_key if vehicle_key is not None else signing_key
        link_key = link_key if link_key is not None else signing_key
        if vehicle_key is not None:
            vehicle_overrides["signing_key"] = vehicle_key  # ValueError from a SITL that cannot sign
        self.sim = SimVehicle(autopilot, seed=seed, start_pos_ned_m=tuple(start_pos_ned_m),
                              hover_error=hover_error, params=params, **vehicle_overrides)
        self.faults = WireFaults()
        self.transport = MemoryTransport(self._to_vehicle)
        kwargs = dict(link_kwargs or {})
        if link_key is not None:
            kwargs["signing_key"] = link_key  # TypeError from a link that cannot sign
        self.link = PymavlinkLink(self.transport, **kwargs)
        self.observations: list[Observation] = []  # every observation the harness polled, oldest first
        self.closed = False
        if connect:
            self.connect(telemetry_hz=telemetry_hz)

    # ------------------------------------------------------------------ clock
    @property
    def now_s(self) -> float:
        """The one clock of a lockstep test: simulated time since the vehicle booted (s)."""
        return self.sim.t_s

    def clock(self) -> float:
        """`now_s` as a callable, for code that takes an injected clock."""
        return self.sim.t_s

    def step(self, dt_s: float = STEP_S, pump: bool = True) -> list[Observation]:
        """Advance the vehicle by dt_s (s) and hand its bytes to the link's transport.

        pump=True: also `link.poll(now_s)` and `link.service(now_s)` (heartbeats, request
        timeouts), returning the new observations; pump=False leaves the bytes queued for the
        code under test to poll itself."""
        data = self.sim.advance(dt_s)
        if data:
            data = self.faults.filter_in(data)
        if data:
            self.transport.feed(data)
        if not pump:
            return []
        obs = self.link.poll(self.now_s)
        self.link.service(self.now_s)
        self.observations.extend(obs)
        return obs

    def advance(self, dt_s: float, step_s: float = STEP_S, pump: bool = True) -> list[Observation]:
        """Advance simulated time by dt_s (s) in ticks of step_s; the observations polled.
        The vehicle's physics step is 1 ms: times are counted in whole microseconds."""
        if not (dt_s >= 0.0 and step_s > 0.0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be >= 0 and step_s > 0, got {dt_s!r}, {step_s!r}")
        out: list[Observation] = []
        end_us = round(self.now_s * 1e6) + round(dt_s * 1e6)
        while (left_us := end_us - round(self.now_s * 1e6)) > 0:
            out += self.step(min(step_s, left_us * 1e-6), pump)
        return out

    def run_until(self, pred: Callable[[], bool], timeout_s: float, step_s: float = STEP_S,
                  pump: bool = True, what: str | None = None) -> float:
        """Advance until pred() is true; return the simulated time it took (s). Raises
        TimeoutError (naming `what`, the mode and arming state) after timeout_s of sim time."""
        t0 = self.now_s
        while not pred():
            if self.now_s - t0 >= timeout_s:
                raise TimeoutError(f"{what or getattr(pred, '__name__', 'condition')} not true after "
                                   f"{timeout_s:g} s of simulated time ({self.describe()})")
            self.step(step_s, pump)
        return self.now_s - t0

    def wait(self, pending: Any, timeout_s: float = 5.0) -> Any:
        """Advance until a link request (`offboard.link.base.Pending`) is done; return it."""
        self.run_until(lambda: pending.done, timeout_s, what=f"request {pending.describe()}")
        return pending

    def connect(self, timeout_s: float = 5.0, telemetry_hz: float = 50.0, ready_timeout_s: float = 90.0) -> None:
        """Heartbeat seen and identified within timeout_s, telemetry requested, and the first
        observation (attitude with a position estimate) within ready_timeout_s: an ArduPilot
        EKF takes tens of simulated seconds to set its origin, like the real one (well under
        a second of wall time here)."""
        self.run_until(lambda: self.link.info is not None, timeout_s, what="autopilot heartbeat")
        self.link.request_telemetry(telemetry_hz, self.now_s)
        n = len(self.observations)
        self.run_until(lambda: len(self.observations) > n, ready_timeout_s, what="first observation")

    # ------------------------------------------------------------------ faults and pilot
    def set_fault(self, kind: str, on: bool = True) -> None:
        """Turn a wire fault on or off: link-loss (no bytes either way), telemetry-loss
        (attitude and position streams dropped; heartbeats, ACKs, parameters pass),
        nan-telemetry (attitude re-encoded with NaN fields, valid CRC)."""
        if kind == "link-loss":
            self.faults.drop_in = self.faults.drop_out = on
        elif kind == "telemetry-loss":
            self.faults.drop_telemetry = on
        elif kind == "nan-telemetry":
            self.faults.nan_attitude = on
        else:
            raise ValueError(f"unknown fault {kind!r}; one of {', '.join(FAULTS)}")

    @contextlib.contextmanager
    def fault(self, kind: str) -> Iterator[SimBench]:
        """`with bench.fault("link-loss"): bench.advance(2.0)`: the fault for the block."""
        self.set_fault(kind, True)
        try:
            yield self
        finally:
            self.set_fault(kind, False)

    def pilot_set_mode(self, mode: str) -> None:
        """The pilot's RC mode switch (vehicle-side names: 'POSCTL', 'LOITER', 'ALT_HOLD', ...)."""
        self.sim.pilot_set_mode(mode)

    # ------------------------------------------------------------------ state
    @property
    def true_pos_ned_m(self) -> Vec3:
        """The simulator's true position (local NED, m): not what the telemetry says."""
        return self.sim.truth.pos_ned_m

    def describe(self) -> str:
        return (f"{self.autopilot} at t={self.now_s:.2f} s, vehicle mode {self.sim.mode_name}, "
                f"{'armed' if self.sim.armed else 'disarmed'}, link mode {self.link.mode_name}")

    def _to_vehicle(self, data: bytes) -> None:
        data = self.faults.filter_out(data)
        if data:
            self.sim.receive(data)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.link.close()

    def __getattr__(self, name: str) -> Any:
        # only called for names SimBench does not define: the VehicleLink is the product's
        if name == "link" or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.link, name)

    def __enter__(self) -> SimBench:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
