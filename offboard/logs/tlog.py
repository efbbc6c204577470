"""MAVLink telemetry logs (.tlog) as Observation streams (see offboard/logs/sources.py)."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from offboard.errors import LogError
from offboard.frames import euler_to_quat
from offboard.logs.format import LogTruncated, read_log_bytes
from offboard.types import Observation


class TlogSource:
    """A MAVLink telemetry log: [8-byte big-endian us timestamp][packet] repeated.

    Attitude: ATTITUDE_QUATERNION (or ATTITUDE); rates from the same message; velocity and
    position: LOCAL_POSITION_NED; specific force: HIGHRES_IMU. Only the first system that
    sends attitude is used (our own outgoing packets carry another system id). Observation
    time is time_boot_ms (1 ms resolution); one observation per attitude message with a new
    time. Framing is checked packet by packet; a bad start byte or CRC stops reading there.
    """

    kind = "tlog"
    config = None

    def __init__(self, path: Path):
        self.path = Path(path)
        self._data = read_log_bytes(self.path)
        self.size_bytes = len(self._data)
        self.position = 0
        self.error: LogError | None = None
        self.meta: dict[str, Any] = {"source": "tlog"}
        self.packets = 0
        self.setpoints: list = []  # SET_ATTITUDE_TARGET seen (t_wall_s, rates, thrust)

    def events(self) -> Iterator[tuple[str, Any]]:
        # The six message types needed are unpacked here with pymavlink's own struct layouts
        # and CRC extras rather than through MAVLink.decode, which builds a message object
        # per packet and was half of the replay time.
        from pymavlink.dialects.v20.ardupilotmega import mavlink_map, x25crc

        data = self._data
        n = len(data)
        pos = 0
        want = {0, 30, 31, 32, 105, 82}
        layouts = {i: (mavlink_map[i].unpacker, mavlink_map[i].crc_extra) for i in want}
        unpack_ts = struct.Struct(">Q").unpack_from
        vehicle = None
        q = rate = vel = pos_ned = acc = None
        last_t = None
        mode = None
        while pos < n:
            if n - pos < 10:
                self.error = LogTruncated(f"{self.path}: truncated at byte {pos}: {n - pos} bytes left, too few for a packet; "
                                      f"{self.packets} packets before it were read", pos)
                return
            magic = data[pos + 8]
            plen = data[pos + 9]
            if magic == 0xFD:
                size = plen + 12 + (13 if data[pos + 10] & 1 else 0)
                hdr = 10
            elif magic == 0xFE:
                size = plen + 8
                hdr = 6
            else:
                self.error = LogError(f"{self.path}: corrupt at byte {pos + 8}: 0x{magic:02x} is not a MAVLink start byte "
                                      f"(0xFE/0xFD); {self.packets} packets before it were read", pos + 8)
                return
            end = pos + 8 + size
            if end > n:
                self.error = LogTruncated(f"{self.path}: truncated at byte {pos}: packet needs {size} bytes, "
                                      f"{n - pos - 8} left; {self.packets} packets before it were read", pos)
                return
            if magic == 0xFD:
                msgid = data[pos + 15] | (data[pos + 16] << 8) | (data[pos + 17] << 16)
                sysid = data[pos + 13]
            else:
                msgid = data[pos + 13]
                sysid = data[pos + 11]
            if msgid in want:
                unpacker, crc_extra = layouts[msgid]
                p0 = pos + 8 + hdr
                crc = x25crc(data[pos + 9:p0 + plen])
                crc.accumulate(bytes((crc_extra,)))
                if crc.crc != data[p0 + plen] | (data[p0 + plen + 1] << 8):
                    self.error = LogError(f"{self.path}: corrupt packet at byte {pos + 8}: invalid MAVLink CRC "
                                          f"(message id {msgid}); {self.packets} packets before it were read", pos + 8)
                    return
                payload = data[p0:p0 + plen]
                if plen < unpacker.size:  # MAVLink 2 trims trailing zeros
                    payload = payload + bytes(unpacker.size - plen)
                try:
                    m = unpacker.unpack(payload[:unpacker.size])
                except struct.error as exc:
                    self.error = LogError(f"{self.path}: corrupt packet at byte {pos + 8}: {exc}; "
                                          f"{self.packets} packets before it were read", pos + 8)
                    return
                if msgid == 82:  # SET_ATTITUDE_TARGET: our own setpoints, for comparison/plots
                    self.setpoints.append((unpack_ts(data, pos)[0] * 1e-6, (m[5], m[6], m[7]), m[8]))
                elif msgid == 0:
                    # custom_mode, type, autopilot, base_mode, ...
                    if sysid == vehicle and m[2] != 8:  # MAV_AUTOPILOT_INVALID: a GCS
                        new = (m[3] & 128 != 0, m[0], m[2])
                        if new != mode:
                            if mode is not None and last_t is not None:
                                yield "tr", [last_t, _mode_name(mode), _mode_name(new), "heartbeat"]
                            mode = new
                elif vehicle is None and msgid in (30, 31):
                    vehicle = sysid
                if sysid == vehicle:
                    if msgid == 31:
                        q = (m[1], m[2], m[3], m[4])
                        rate = (m[5], m[6], m[7])
                    elif msgid == 30:
                        if q is None or self._att_only:
                            self._att_only = True
                            q = euler_to_quat(m[1], m[2], m[3])
                        rate = (m[4], m[5], m[6])
                    elif msgid == 32:
                        vel = (m[4], m[5], m[6])
                        pos_ned = (m[1], m[2], m[3])
                    elif msgid == 105:
                        acc = (m[1], m[2], m[3])
                    if msgid in (30, 31) and vel is not None and q is not None:
                        t = m[0] / 1000.0
                        if last_t is None or t > last_t:
                            last_t = t
                            yield "o", Observation(t, q, rate, vel, None, pos_ned, acc)
            self.packets += 1
            pos = end
            self.position = pos

    _att_only = False


def _mode_name(mode: tuple[bool, int, int]) -> str:
    """(armed, custom_mode, MAV_AUTOPILOT) -> 'OFFBOARD (armed)', 'GUIDED_NOGPS (disarmed)', ...:
    the autopilot's own mode names (offboard/dialect.py), the number only for an unknown one."""
    from offboard.dialect import identify

    armed, custom, autopilot = mode
    dialect = identify(autopilot)
    name = dialect.mode_name(custom) if dialect is not None else f"mode {custom}"
    return f"{name} ({'armed' if armed else 'disarmed'})"
