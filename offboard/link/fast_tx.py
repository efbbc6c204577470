"""The link's per-tick setpoint frames without pymavlink's message objects, byte-identical.

set_attitude_target / set_position_target_local_ned(mav, <the *_encode arguments>) return the
bytes `mav.<name>_encode(...).pack(mav)` returns: the message's own struct packer with its
arguments in its pack order, MAVLink 2 trailing-zero truncation (at least one payload byte),
the header with mav.seq / srcSystem / srcComponent, the CRC-16/MCRF4XX with the CRC extra; the
same exceptions for a value its packer refuses. When the MAVLink object signs (or fastcrc is
absent) they are pymavlink's encode + pack. tests/link/test_fast_tx.py checks the bytes.
"""

from __future__ import annotations

import struct
from typing import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["set_attitude_target", "set_position_target_local_ned"]

_crc16 = mavlink.mcrf4xx  # what pymavlink's x25crc uses (None: fastcrc absent, pymavlink packs)
_HEAD = struct.Struct("<BBBBBBBHB")  # MAVLink_header.pack, MAVLink 2
_CRC = struct.Struct("<H")
_SAT = mavlink.MAVLink_set_attitude_target_message
_SPT = mavlink.MAVLink_set_position_target_local_ned_message


def _frame(mav, msg_id: int, crc_extra: bytes, payload: bytes) -> bytes:
    """MAVLink_message._pack for an unsigned MAVLink 2 frame (hot path: must stay identical)."""
    p = payload.rstrip(b"\x00") or payload[:1]  # pymavlink strips trailing zeros down to 1 byte
    body = _HEAD.pack(253, len(p), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent, msg_id & 0xFFFF, msg_id >> 16) + p
    return body + _CRC.pack(_crc16(crc_extra, _crc16(body[1:], 0xFFFF)))


_SAT_ID, _SAT_EXTRA, _sat_pack = _SAT.id, bytes([_SAT.crc_extra]), _SAT.unpacker.pack
_SPT_ID, _SPT_EXTRA, _spt_pack = _SPT.id, bytes([_SPT.crc_extra]), _SPT.unpacker.pack


def set_attitude_target(mav, time_boot_ms: int, target_system: int, target_component: int, type_mask: int,
                        q: Sequence[float], body_roll_rate: float, body_pitch_rate: float, body_yaw_rate: float,
                        thrust: float) -> bytes:
    """mav.set_attitude_target_encode(...).pack(mav) (rates rad/s FRD, thrust 0..1)."""
    if mav.signing.sign_outgoing or _crc16 is None:
        return mav.set_attitude_target_encode(time_boot_ms, target_system, target_component, type_mask, q,
                                              body_roll_rate, body_pitch_rate, body_yaw_rate, thrust).pack(mav)
    # MAVLink_set_attitude_target_message.pack's argument order
    return _frame(mav, _SAT_ID, _SAT_EXTRA, _sat_pack(time_boot_ms, q[0], q[1], q[2], q[3], body_roll_rate,
                                                      body_pitch_rate, body_yaw_rate, thrust, target_system,
                                                      target_component, type_mask))


def set_position_target_local_ned(mav, time_boot_ms: int, target_system: int, target_component: int,
                                  coordinate_frame: int, type_mask: int, x: float, y: float, z: float,
                                  vx: float, vy: float, vz: float, afx: float, afy: float, afz: float,
                                  yaw: float, yaw_rate: float) -> bytes:
    """mav.set_position_target_local_ned_encode(...).pack(mav) (NED m, m/s, m/s^2, rad, rad/s)."""
    if mav.signing.sign_outgoing or _crc16 is None:
        return mav.set_position_target_local_ned_encode(time_boot_ms, target_system, target_component,
                                                        coordinate_frame, type_mask, x, y, z, vx, vy, vz,
                                                        afx, afy, afz, yaw, yaw_rate).pack(mav)
    # MAVLink_set_position_target_local_ned_message.pack's argument order
    return _frame(mav, _SPT_ID, _SPT_EXTRA, _spt_pack(time_boot_ms, x, y, z, vx, vy, vz, afx, afy, afz, yaw,
                                                      yaw_rate, type_mask, target_system, target_component,
                                                      coordinate_frame))
