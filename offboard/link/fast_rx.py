"""A faster pymavlink parser for the link's receive path, with pymavlink's exact results.

FastMAVLink.parse_buffer is pymavlink's MAVLink.parse_buffer (robust parsing) written as one
loop over the buffer instead of one parse_char call per message, and it decodes the common
frame itself: MAVLink 2, incompat_flags 0 (unsigned), a message id the dialect knows, the CRC
(with CRC extra) right, no signing key and no callback set. That frame becomes the same
message object pymavlink's decode builds (same class, same __dict__ keys in the same order,
same values and types: ints, floats, bytes, str, lists; same _header, _msgbuf, _payload, _crc).
Every other frame (MAVLink 1, signed, bad flags, bad CRC, unknown id) goes to pymavlink's own
decode, and garbage between frames becomes the same MAVLink_bad_data; the parser's counters
(total_packets_received, total_bytes_received, total_receive_errors) and buffer state end the
same. With a signing key (or a callback, or robust parsing off) it is pymavlink unchanged.
About 0.4x pymavlink's CPU per message on the downlink of the default PX4 lockstep mission
(`python tools/bench_codec.py`); tests/link/test_fast_rx.py checks the equality on random input.
"""

from __future__ import annotations

from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["FastMAVLink", "decoder_for"]

_V1 = mavlink.PROTOCOL_MARKER_V1
_V2 = mavlink.PROTOCOL_MARKER_V2
_crc16 = mavlink.mcrf4xx  # fastcrc's CRC-16/MCRF4XX, what pymavlink's x25crc uses (None: absent)
_new = object.__new__
_Header = mavlink.MAVLink_header
_BadData = mavlink.MAVLink_bad_data
_MAVError = mavlink.MAVError

# decoder(frame, mlen, seq, sysid, compid, compat) -> the message; None (pymavlink decodes it then)
# if its CRC is wrong or the class's constructor refuses a value
Decoder = Callable[[bytearray, int, int, int, int, int], "mavlink.MAVLink_message | None"]
_DECODERS: dict[int, Decoder | None] = {}


def _fields_plan(cls) -> list[str]:
    """Python expressions (over the unpacked tuple t) for the constructor's arguments, exactly
    as pymavlink's decode orders them, slices arrays and strips strings (pymavlink's no-array
    shortcut t[order] is this loop's t[tip] when every length is 1)."""
    t0 = cls.unpacker.unpack(bytes(cls.unpacker.size))
    len_map = cls.lengths
    exprs: list[str] = []
    for order in cls.orders:
        n = len_map[order]
        tip = sum(len_map[:order])
        if isinstance(t0[tip], bytes):
            exprs.append(f"t[{tip}].rstrip(b'\\x00')")
        elif n == 1:
            exprs.append(f"t[{tip}]")
        else:
            exprs.append(f"list(t[{tip}:{tip + n}])")
    return exprs


def _plain_init(cls, nargs: int) -> dict | None:
    """The instance __dict__ of cls(*args) when its __init__ only stores each argument under its
    field name (checked with sentinels) and every other key is a shared constant; else None."""
    marks = [object() for _ in range(nargs)]
    try:
        a, b = cls(*marks), cls(*marks)
    except Exception:  # noqa: BLE001 - e.g. a string field decoded in __init__
        return None
    for i, name in enumerate(cls.fieldnames):
        if a.__dict__.get(name) is not marks[i]:
            return None
    for k, v in a.__dict__.items():
        if k in cls.fieldnames or k in ("_header", "_payload", "_msgbuf", "_crc", "_signed", "_link_id"):
            continue
        if v is not b.__dict__[k] and not isinstance(v, (str, int, type(None))):
            return None
    return a.__dict__ if len(a.__dict__) == len(b.__dict__) else None


def _make_decoder(cls) -> Decoder:
    """decode(frame, mlen, seq, sysid, compid, compat) for one message class: None if the CRC
    (over frame[1:-2] and the CRC extra) is wrong, else the payload frame[10:-2] (unsigned
    MAVLink 2) zero-padded to the struct size, unpacked and built as pymavlink's decode does."""
    args = _fields_plan(cls)
    size = cls.unpacker.size
    env = {"crc16": _crc16, "EXTRA": bytes([cls.crc_extra]), "_new": _new, "_Header": _Header, "C": cls, "unpack_from": cls.unpacker.unpack_from,
           "unpack": cls.unpacker.unpack, "SIZE": size, "ZEROS": [bytes(k) for k in range(size + 1)]}
    plain = _plain_init(cls, len(args))
    head = ["def decode(mb, mlen, seq, sysid, compid, compat):",
            "    crc = mb[-2] | (mb[-1] << 8)",
            "    if crc16(EXTRA, crc16(mb[1:-2], 0xFFFF)) != crc:",
            "        return None",
            "    if mlen >= SIZE:",
            "        t = unpack_from(mb, 10)",
            "    else:",
            "        t = unpack(bytes(mb[10:10 + mlen]) + ZEROS[SIZE - mlen])",
            "    h = _new(_Header)",
            # MAVLink_header.__init__'s keys, in its order
            "    h.__dict__ = {'mlen': mlen, 'seq': seq, 'srcSystem': sysid, 'srcComponent': compid,",
            f"                  'msgId': {cls.id}, 'incompat_flags': 0, 'compat_flags': compat}}"]
    if plain is None:  # the class's own constructor, then what decode sets after it
        # a value its __init__ cannot take: None, and pymavlink's decode says why (BAD_DATA)
        body = ["    try:", f"        m = C({', '.join(args)})", "    except Exception:", "        return None",
                "    m._signed = False", "    m._msgbuf = mb", "    m._payload = mb[6:-2]",
                "    m._crc = crc", "    m._header = h", "    return m"]
    else:
        items = []
        for k, v in plain.items():
            if k in cls.fieldnames:
                items.append(f"{k!r}: {args[cls.fieldnames.index(k)]}")
            elif k == "_header":
                items.append("'_header': h")
            elif k == "_payload":
                items.append("'_payload': mb[6:-2]")  # sic: pymavlink's offset 6 on MAVLink 2 too
            elif k == "_msgbuf":
                items.append("'_msgbuf': mb")
            elif k == "_crc":
                items.append("'_crc': crc")
            elif k == "_signed":
                items.append("'_signed': False")
            else:  # shared constants (_fieldnames, _type, _link_id None, _instances, ...)
                env["K_" + k] = v
                items.append(f"{k!r}: K_{k}")
        body = ["    m = _new(C)", "    m.__dict__ = {" + ", ".join(items) + "}", "    return m"]
    exec("\n".join(head + body), env)  # noqa: S102 - generated from the dialect's own tables
    return env["decode"]


def decoder_for(msg_id: int) -> Decoder | None:
    """The fast decoder of a known message id (built on first use), None for an unknown id."""
    try:
        return _DECODERS[msg_id]
    except KeyError:
        cls = mavlink.mavlink_map.get(msg_id)
        d = _DECODERS[msg_id] = _make_decoder(cls) if cls is not None else None
        return d


class FastMAVLink(mavlink.MAVLink):
    """pymavlink's MAVLink with a faster parse_buffer of identical results (see the module)."""

    def parse_buffer(self, s):
        """Input some bytes, return the new messages (None if none): pymavlink's parse_buffer."""
        if (self.signing.secret_key is not None or self.callback is not None or not self.robust_parsing
                or _crc16 is None or mavlink.MAVLINK_IGNORE_CRC):
            return mavlink.MAVLink.parse_buffer(self, s)
        # Hot path (every telemetry message): must stay identical to pymavlink's parse_char /
        # __parse_char_legacy / decode loop, frame by frame, including its counters.
        buf = self.buf
        buf.extend(s)
        self.total_bytes_received += len(s)
        i = self.buf_index
        n = len(buf)
        out: list = []
        errors = 0
        decoders = _DECODERS
        try:
            while i < n:
                c0 = buf[i]
                if c0 != _V2 and c0 != _V1:  # garbage up to the next marker: one BAD_DATA
                    j = buf.find(b"\xfd", i + 1)
                    k = buf.find(b"\xfe", i + 1)
                    j = n if j < 0 and k < 0 else (k if j < 0 else (j if k < 0 else min(j, k)))
                    out.append(_BadData(buf[i:j], "Bad prefix"))
                    self.expected_length = mavlink.HEADER_LEN_V1 + 2
                    errors += 1
                    i = j
                    continue
                if n - i < 3:
                    break
                header_len = 10 if c0 == _V2 else 6
                inc = buf[i + 2]
                want = buf[i + 1] + header_len + 2
                if c0 == _V2 and inc & 1:
                    want += mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
                self.expected_length = want
                if n - i < want:
                    break
                self.expected_length = header_len + 2
                j = i + want
                mb = buf[i:j]
                i = j
                if c0 == _V2 and inc == 0:
                    mid = mb[7] | (mb[8] << 8) | (mb[9] << 16)
                    try:
                        dec = decoders[mid]
                    except KeyError:
                        dec = decoder_for(mid)
                    m = dec(mb, mb[1], mb[4], mb[5], mb[6], mb[3]) if dec is not None else None
                    if m is not None:
                        out.append(m)
                        continue
                # anything else is pymavlink's: MAVLink 1, signed, bad flags or CRC, unknown id
                if c0 == _V2 and (inc & ~mavlink.MAVLINK_IFLAG_SIGNED) != 0:
                    out.append(_BadData(mb, "invalid incompat_flags 0x%x 0x%x %u"
                                        % (inc, c0, self.expected_length)))
                    errors += 1
                    continue
                try:
                    out.append(self.decode(mb))
                except _MAVError as reason:
                    out.append(_BadData(mb, reason.message))
                    errors += 1
        finally:
            self.have_prefix_error = False
            self.total_receive_errors += errors
            self.total_packets_received += len(out)
            if i != 0 and i == n:  # nothing left: a fresh buffer, as parse_char frees it
                self.buf = bytearray()
                self.buf_index = 0
            else:
                self.buf_index = i
        return out or None
