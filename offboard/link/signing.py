"""MAVLink 2 message signing: the key file and pymavlink's signing state.

Key file: 32 raw bytes, or 64 hexadecimal characters (whitespace around them ignored), the
same secret the autopilot holds (ArduPilot: set with SETUP_SIGNING; PX4: its signing key).
With a key the link signs every packet it sends and refuses every incoming packet that is
unsigned or wrongly signed (pymavlink's parser rejects it; the link counts it in
stats.unsigned). The signature timestamp is the one clock read that is not the driving clock:
MAVLink signing needs 10 us units since 2015-01-01 (Unix time), and a receiver refuses a new
stream whose timestamp is more than a minute behind its own.
"""

from __future__ import annotations

import os
import time

from offboard.errors import ConfigError

KEY_LEN = 32
SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01T00:00:00Z


def parse_key(data: bytes, source: str = "signing key") -> bytes:
    """32 raw bytes or 64 hex characters -> the 32-byte key; ConfigError naming the source."""
    if len(data) == KEY_LEN:
        return bytes(data)
    text = data.strip()
    if len(text) == 2 * KEY_LEN:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise ConfigError(f"{source}: a signing key is 32 raw bytes or 64 hex characters "
                      f"(got {len(data)} bytes)")


def load_key(path: str | os.PathLike) -> bytes:
    """Read a signing key file (32 raw bytes or 64 hex chars); ConfigError naming the file."""
    try:
        with open(path, "rb") as f:
            data = f.read(4096)
    except OSError as exc:
        raise ConfigError(f"signing key file {os.fspath(path)!r}: {exc.strerror or exc}") from None
    return parse_key(data, f"signing key file {os.fspath(path)!r}")


def setup_signing(mav, key: bytes, *, initial_timestamp: int | None = None) -> None:
    """What pymavlink's mavutil setup_signing does, on a bare MAVLink object: sign outgoing,
    check incoming, let no unsigned message in (a callback, not None: with None pymavlink does
    not count the refusals in reject_count). The timestamp: 10 us units since 2015-01-01,
    from Unix time now unless given."""
    s = mav.signing
    s.secret_key = parse_key(key)
    s.sign_outgoing = True
    s.allow_unsigned_callback = lambda _mav, _mid: False
    s.timestamp = (int(max(0.0, time.time() - SIGNING_EPOCH_UNIX_S) * 100_000) if initial_timestamp is None
                   else int(initial_timestamp))
