"""Wire-level fault injection for lockstep runs: sits between the simulated vehicle's bytes and
the link (and between our bytes and the vehicle). Used by `offboard sim --fault` and tests.

Modes (combinable): drop_in (all vehicle->us bytes: link loss), drop_out (us->vehicle),
drop_telemetry (attitude / position streams only; heartbeats, acks, params still pass),
nan_attitude (ATTITUDE_QUATERNION / ATTITUDE re-encoded with NaN fields, CRC valid).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

TELEMETRY_IDS = {mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                 mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
                 mavlink.MAVLINK_MSG_ID_ODOMETRY, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT}


class WireFaults:
    def __init__(self):
        self.drop_in = False
        self.drop_out = False
        self.drop_telemetry = False
        self.nan_attitude = False
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._enc: dict[tuple[int, int], mavlink.MAVLink] = {}
        self.corrupted = 0

    @property
    def active(self) -> bool:
        return self.drop_in or self.drop_telemetry or self.nan_attitude

    def filter_in(self, data: bytes) -> bytes:
        if not data:
            return data
        msgs = self._parser.parse_buffer(data) or []  # always parse: keeps packet framing
        if self.drop_in:
            return b""
        if not (self.drop_telemetry or self.nan_attitude):
            return b"".join(bytes(m.get_msgbuf()) for m in msgs if m.get_msgId() >= 0)
        out = []
        for m in msgs:
            mid = m.get_msgId()
            if mid < 0:
                continue
            if self.drop_telemetry and mid in TELEMETRY_IDS:
                continue
            if self.nan_attitude and mid in (mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, mavlink.MAVLINK_MSG_ID_ATTITUDE):
                key = (m.get_srcSystem(), m.get_srcComponent())
                enc = self._enc.setdefault(key, mavlink.MAVLink(None, srcSystem=key[0], srcComponent=key[1]))
                nan = float("nan")
                if mid == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
                    m2 = enc.attitude_quaternion_encode(m.time_boot_ms, nan, nan, nan, nan, m.rollspeed, m.pitchspeed, m.yawspeed)
                else:
                    m2 = enc.attitude_encode(m.time_boot_ms, nan, nan, nan, m.rollspeed, m.pitchspeed, m.yawspeed)
                out.append(bytes(m2.pack(enc)))
                enc.seq = (enc.seq + 1) % 256
                self.corrupted += 1
                continue
            out.append(bytes(m.get_msgbuf()))
        return b"".join(out)

    def filter_out(self, data: bytes) -> bytes:
        return b"" if self.drop_out else data


class LossyTransport:
    """A Transport wrapper for real-time soak runs: each whole MAVLink packet is lost with
    probability `loss` (both ways) and incoming packets are delayed by a uniform jitter in
    [0, jitter_s] (order kept: a packet never overtakes the one before). `clock` is the
    driving clock (s) the delays are measured on; `seed` makes the loss pattern repeatable."""

    def __init__(self, inner, clock, loss: float = 0.01, jitter_s: float = 0.0, seed: int = 0):
        import random  # noqa: PLC0415 - only the soak tool uses this wrapper

        self.inner, self.clock = inner, clock
        self.loss, self.jitter_s = loss, jitter_s
        self._rng = random.Random(seed)
        self._rx = mavlink.MAVLink(None)
        self._rx.robust_parsing = True
        self._queue: list[tuple[float, bytes]] = []
        self.lost_in = self.lost_out = 0

    def read(self) -> bytes:
        now = self.clock()
        data = self.inner.read()
        if data:
            last = self._queue[-1][0] if self._queue else now
            for m in self._rx.parse_buffer(data) or []:
                if m.get_msgId() < 0:
                    continue
                if self._rng.random() < self.loss:
                    self.lost_in += 1
                    continue
                last = max(last, now + self._rng.uniform(0.0, self.jitter_s))
                self._queue.append((last, bytes(m.get_msgbuf())))
        n = 0
        while n < len(self._queue) and self._queue[n][0] <= now:
            n += 1
        out = b"".join(b for _, b in self._queue[:n])
        del self._queue[:n]
        return out

    def write(self, data: bytes) -> None:
        if self._rng.random() < self.loss:  # the link writes one packet per call
            self.lost_out += 1
            return
        self.inner.write(data)

    def fileno(self):
        return self.inner.fileno()

    def close(self) -> None:
        self.inner.close()
