"""Fast MAVLink 2 framing of the SITL's outbound messages, byte for byte pymavlink's pack().

Hot path: the suite's SITL emits ~1.85 M messages, and pymavlink spends ~4 us on each building
a MAVLink_message, a MAVLink_header and a bytearray per pack(). Here each message class gets, once,
a payload function generated from the class's own metadata (constructor field order and
defaults, wire order `ordered_fieldnames`, `array_lengths`, char fields packed whole, its
`unpacker` struct), and `frame` lays out what MAVLink_message._pack lays out for an UNSIGNED
MAVLink 2 encoder: magic 0xFD, payload length after trailing-zero truncation (at least one byte
kept), incompat 0, compat 0, seq, sysid, compid, 24-bit msgid, payload, CRC-16/MCRF4XX over all
of it but the magic, then the message's crc_extra. Signing is NOT handled: a signing encoder
must use pymavlink's pack (sitl.endpoint does). tests/sitl/test_wire.py checks the bytes
against pymavlink for every message the SITL sends, on random field values.
"""

from __future__ import annotations

import struct
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

if mavlink.mcrf4xx is not None:        # fastcrc's C CRC, what pymavlink itself uses
    _mcrf4xx: Callable[[bytes], int] = mavlink.mcrf4xx
else:  # pragma: no cover - pymavlink's pure-Python fallback, same checksum
    def _mcrf4xx(data: bytes) -> int:
        return mavlink.x25crc(data).crc

# what follows the magic: len, incompat_flags 0, compat_flags 0, seq, sysid, compid, msgid (24 bit)
_HEAD = struct.Struct("<BxxBBBHB")
_CRC = struct.Struct("<H")


class Spec:
    """One message class's encoding: payload(*constructor args) -> full (untruncated) payload."""

    __slots__ = ("cls", "msgid", "id_lo", "id_hi", "extra", "payload", "fieldnames", "char_fields")

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.msgid = cls.id
        self.id_lo, self.id_hi = cls.id & 0xFFFF, cls.id >> 16
        self.extra = bytes((cls.crc_extra,))
        self.fieldnames = list(cls.fieldnames)
        types = dict(zip(cls.fieldnames, cls.fieldtypes))
        self.char_fields = frozenset(n for n, t in types.items() if t.startswith("char"))
        self.payload = _payload_function(cls, self.char_fields)


def _payload_function(cls: type, char_fields: frozenset[str]) -> Callable[..., bytes]:
    """Generate `def payload(<constructor args>): return cls.unpacker.pack(<wire order>)`,
    the argument expressions exactly those of the class's generated pack() (arrays indexed
    element by element, char arrays passed whole as the raw bytes the constructor took)."""
    names = list(cls.fieldnames)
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


_SPECS: dict[type, Spec] = {}


def spec(cls: type) -> Spec:
    """The (cached) encoding of a pymavlink message class."""
    s = _SPECS.get(cls)
    if s is None:
        s = _SPECS[cls] = Spec(cls)
    return s


def frame(s: Spec, payload: bytes, seq: int, sysid: int, compid: int) -> bytes:
    """One unsigned MAVLink 2 frame: what `s.cls(...).pack(mav)` returns for an unsigned v2
    MAVLink `mav` with this seq / srcSystem / srcComponent (same truncation, same CRC)."""
    p = payload.rstrip(b"\x00") or payload[:1]     # pymavlink keeps at least one byte
    m = _HEAD.pack(len(p), seq, sysid, compid, s.id_lo, s.id_hi) + p
    return b"\xfd" + m + _CRC.pack(_mcrf4xx(m + s.extra))


def object_args(msg: Any, s: Spec) -> list[Any]:
    """A built message's constructor arguments back (char fields: the raw bytes it was given)."""
    chars = s.char_fields
    return [getattr(msg, f"_{n}_raw" if n in chars else n) for n in s.fieldnames]
