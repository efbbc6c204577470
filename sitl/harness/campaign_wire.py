"""The scenario's sensing chain as a lockstep vehicle: the SITL's bytes reach the product's link
latency_s late and not at all inside drop-out windows, and the camera sees the pose of the same
delayed instant.

`DelayedVehicle` is duck-typed as the vehicle `sitl.harness.lockstep.fly_lockstep` expects
(receive, advance, t_s, truth, crashed, mode_name, pilot_set_mode): the product's runtime flies
it unchanged. What we send reaches the vehicle at once (the latency is the whole sensing chain's:
image and telemetry arrive together, as a synchronised companion computer pairs them). `truth`
is the vehicle's truth NOW (what the flight is judged by); `seen_pose()` is the pose the camera
saw latency_s ago. Drop-outs: a seeded Poisson process (dropout_per_s, each dropout_len_s long)
of windows in which every byte from the vehicle is lost; armed by `dropouts_on` (the campaign
arms it at servo engagement: the perturbation is of the servo, not of the takeoff).
Times: the SITL's simulated time (s).
"""

from __future__ import annotations

import random
from collections import deque

from offboard.types import Quat, Vec3


class DelayedVehicle:
    """A SimVehicle (or any lockstep vehicle) behind a delayed, lossy downlink."""

    # delaying or dropping whole advance() chunks keeps the inner vehicle's packets whole
    EMITS_WHOLE_PACKETS = True

    def __init__(self, sim, latency_s: float = 0.0, dropout_per_s: float = 0.0, dropout_len_s: float = 0.0,
                 seed: int = 0):
        self.sim = sim
        self.latency_s = latency_s
        self.dropout_per_s = dropout_per_s
        self.dropout_len_s = dropout_len_s
        self.dropouts_on = False
        self.dropouts = 0                 # drop-out windows begun
        self._rng = random.Random(seed)
        self._drop_until = -1.0
        self._q: deque[tuple[float, bytes]] = deque()
        t = sim.t_s
        tr = sim.truth
        self._poses: deque[tuple[float, Vec3, Quat]] = deque([(t, tr.pos_ned_m, tr.q_wxyz)])

    # --- the vehicle's interface, passed through -----------------------------------------
    @property
    def t_s(self) -> float:
        return self.sim.t_s

    @property
    def truth(self):
        return self.sim.truth

    @property
    def crashed(self) -> bool:
        return bool(self.sim.crashed)

    @property
    def mode_name(self):
        return self.sim.mode_name

    def pilot_set_mode(self, name: str) -> None:
        self.sim.pilot_set_mode(name)

    def receive(self, data: bytes) -> None:
        self.sim.receive(data)

    # --- the delayed, lossy downlink -------------------------------------------------------
    def advance(self, dt_s: float) -> bytes:
        """Step the vehicle by dt_s; the bytes due now (emitted latency_s ago, not dropped)."""
        data = self.sim.advance(dt_s)
        t = self.sim.t_s
        if self.dropouts_on and t >= self._drop_until and self._rng.random() < self.dropout_per_s * dt_s:
            self._drop_until = t + self.dropout_len_s
            self.dropouts += 1
        dropping = self.dropouts_on and t < self._drop_until
        tr = self.sim.truth
        poses = self._poses
        poses.append((t, tr.pos_ned_m, tr.q_wxyz))
        while len(poses) > 1 and poses[1][0] <= t - self.latency_s + 1e-9:
            poses.popleft()
        if self.latency_s <= 0.0:
            return b"" if dropping else data
        if data and not dropping:
            self._q.append((t + self.latency_s, data))
        out = bytearray()
        q = self._q
        while q and q[0][0] <= t + 1e-9:
            out += q.popleft()[1]
        return bytes(out)

    def seen_pose(self) -> tuple[Vec3, Quat]:
        """(pos_ned_m, q_wxyz) of the newest instant at least latency_s old (the camera's)."""
        _, p, q = self._poses[0]
        return p, q
