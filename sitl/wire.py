"""Fast MAVLink 2 framing of the SITL's outbound messages, byte for byte pymavlink's pack().

Hot path: every message the SITL emits; pymavlink builds a MAVLink_message, a MAVLink_header
and a bytearray per pack() (the SITL's advance with and without these packers:
`python tools/bench_codec.py`). Here each
message class gets, once, a payload function generated from the class's own metadata
(constructor field order and defaults, wire order `ordered_fieldnames`, `array_lengths`, char
fields packed whole, its `unpacker` struct), and `frame` lays out what MAVLink_message._pack
lays out for an UNSIGNED MAVLink 2 encoder: magic 0xFD, payload length after trailing-zero
truncation (at least one byte kept), incompat 0, compat 0, seq, sysid, compid, 24-bit msgid,
payload, CRC-16/MCRF4XX over all of it but the magic, then the message's crc_extra. Signing is NOT
handled: a signing encoder must use pymavlink's pack (sitl.endpoint does).

Input, the same way round: `parse` decodes a buffer of whole, unsigned, CRC-valid v2 frames to
the objects MAVLink.decode builds, and declines (None) anything else for pymavlink to handle.
tests/sitl/test_wire.py checks both against pymavlink for every message the SITL sends and
receives (random field values) and every class of the dialect.
"""

from __future__ import annotations

import functools
import struct
from operator import attrgetter
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

if getattr(mavlink, "mcrf4xx", None) is not None:     # fastcrc's C CRC, what pymavlink uses
    _mcrf4xx: Callable[[bytes], int] = mavlink.mcrf4xx
else:  # pragma: no cover - pymavlink's pure-Python fallback, same checksum
    def _mcrf4xx(data: bytes) -> int:
        return mavlink.x25crc(data).crc

# what follows the magic: len, incompat_flags 0, compat_flags 0, seq, sysid, compid, msgid (24 bit)
_HEAD = struct.Struct("<BxxBBBHB")
_CRC = struct.Struct("<H")
_HEAD_IN = struct.Struct("<BBBBBBHB")    # len, incompat, compat, seq, sysid, compid, msgid


class Spec:
    """One message class's encoding: payload(*constructor args) -> full (untruncated) payload."""

    __slots__ = ("cls", "id_lo", "id_hi", "extra", "payload", "unpack", "size", "args", "getter")

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.id_lo, self.id_hi = cls.id & 0xFFFF, cls.id >> 16
        self.extra = bytes((cls.crc_extra,))
        types = dict(zip(cls.fieldnames, cls.fieldtypes))
        char_fields = frozenset(n for n, t in types.items() if t.startswith("char"))
        self.payload = _payload_function(cls, char_fields)
        self.unpack, self.size = cls.unpacker.unpack, cls.unpacker.size
        self.args = _args_function(cls, char_fields)
        # a built object's constructor arguments back (char fields: the raw bytes it was given)
        attrs = [f"_{n}_raw" if n in char_fields else n for n in cls.fieldnames]
        get = attrgetter(*attrs)
        self.getter = get if len(attrs) > 1 else (lambda m: (get(m),))   # always a tuple


def _payload_function(cls: type, char_fields: frozenset[str]) -> Callable[..., bytes]:
    """Generate `def payload(<constructor args>): return cls.unpacker.pack(<wire order>)`,
    the argument expressions exactly those of the class's generated pack() (arrays indexed
    element by element, char arrays passed whole as the raw bytes the constructor took)."""
    names = list(cls.fieldnames)
    code = cls.__init__.__code__
    if code.co_varnames[1:code.co_argcount] != tuple(names):     # the constructor's order is ours
        raise TypeError(f"{cls.__name__}: constructor arguments are not its fieldnames")
    init_defaults = cls.__init__.__defaults__ or ()
    args = []
    for name, alen in zip(cls.ordered_fieldnames, cls.array_lengths):
        if name in char_fields or alen == 0:
            args.append(name)
        else:
            args.extend(f"{name}[{i}]" for i in range(alen))
    src = f"def payload({', '.join(names)}):\n    return _pack({', '.join(args)})\n"
    scope: dict[str, Any] = {"_pack": cls.unpacker.pack}
    exec(compile(src, f"<sitl.wire {cls.msgname}>", "exec"), scope)
    fn = scope["payload"]
    fn.__defaults__ = init_defaults          # the same extension-field defaults as __init__
    return fn


def _args_function(cls: type, char_fields: frozenset[str]) -> Callable[[tuple[Any, ...]], tuple[Any, ...]]:
    """Generate `def args(t): return (<constructor args>)` from the unpacked payload tuple `t`,
    as MAVLink.decode rebuilds them: fields back in constructor order, arrays as lists (a
    length-1 field as its value), char fields as bytes with the trailing NULs stripped."""
    lens, order = cls.lengths, cls.orders
    exprs = []
    for i, name in enumerate(cls.fieldnames):
        o = order[i]
        n, tip = lens[o], sum(lens[:o])
        if name in char_fields:
            exprs.append(f't[{tip}].rstrip(b"\\x00")')
        elif n == 1:
            exprs.append(f"t[{tip}]")
        else:
            exprs.append(f"list(t[{tip}:{tip + n}])")
    src = f"def args(t):\n    return ({', '.join(exprs)},)\n"
    scope: dict[str, Any] = {}
    exec(compile(src, f"<sitl.wire {cls.msgname} args>", "exec"), scope)
    return scope["args"]


@functools.cache
def spec(cls: type) -> Spec:
    """The (cached) encoding of a pymavlink message class."""
    return Spec(cls)


def frame(s: Spec, payload: bytes, seq: int, sysid: int, compid: int) -> bytes:
    """One unsigned MAVLink 2 frame: what `s.cls(...).pack(mav)` returns for an unsigned v2
    MAVLink `mav` with this seq / srcSystem / srcComponent (same truncation, same CRC)."""
    p = payload.rstrip(b"\x00") or payload[:1]     # pymavlink keeps at least one byte
    m = _HEAD.pack(len(p), seq, sysid, compid, s.id_lo, s.id_hi) + p
    return b"\xfd" + m + _CRC.pack(_mcrf4xx(m + s.extra))


def parse(data: bytes) -> list[Any] | None:
    """Decode a buffer that is nothing but whole, unsigned, CRC-valid MAVLink 2 frames of known
    ids (what a client sends in lockstep) into the objects pymavlink's parse_buffer returns for
    it (same fields, header, _msgbuf, _crc); None for anything else (v1, signed, flags, bad
    CRC, unknown id, a partial frame, garbage), which the caller then gives to pymavlink.
    Hot path of the SITL's input: must stay equal to MAVLink.parse_buffer + decode."""
    if mavlink.MAVLINK_IGNORE_CRC:
        return None
    data = bytes(data)
    out = []
    i, n = 0, len(data)
    mmap = mavlink.mavlink_map
    while i < n:
        if data[i] != 0xFD or i + 12 > n:
            return None
        mlen, incompat, compat, seq, sysid, compid, id_lo, id_hi = _HEAD_IN.unpack_from(data, i + 1)
        end = i + 12 + mlen
        if incompat or end > n:
            return None
        msgid = id_lo | (id_hi << 16)
        cls = mmap.get(msgid)
        if cls is None:
            return None
        s = spec(cls)
        crc = data[end - 2] | (data[end - 1] << 8)
        if crc != _mcrf4xx(data[i + 1:end - 2] + s.extra):
            return None
        p = data[i + 10:end - 2]
        if mlen < s.size:
            p = p + bytes(s.size - mlen)
        try:
            m = cls(*s.args(s.unpack(p[:s.size])))
        except Exception:       # pymavlink: "Unable to instantiate" (BAD_DATA): let it say so
            return None
        msgbuf = bytearray(data[i:end])
        m._msgbuf = msgbuf
        m._payload = msgbuf[6:-2]       # (sic) what pymavlink's decode stores
        m._crc = crc
        m._header = mavlink.MAVLink_header(msgid, incompat, compat, mlen, seq, sysid, compid)
        out.append(m)
        i = end
    return out
