"""MAVSDK's console log (`[Info ] ...` on stdout) routed to the Python logger "offboard.mavsdk"
(mavsdk.log_subscribe is process-wide: installed once). debug/info are silent unless logging is
configured; warnings/errors reach stderr through logging's last-resort handler. Lines our own
probing provokes are demoted to debug."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

log = logging.getLogger("offboard.mavsdk")

# MAVSDK lines our own WRONG_TYPE probing in the param worker provokes: not news
_EXPECTED_NOISE = ("Wrong type in param", "Comparison type mismatch")
_LOG_LEVELS = {0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR}
_state: dict[str, Any] = {"routed": False, "raw_added": None}


def note_raw_added(clock: Callable[[], float]) -> None:
    """A raw:// connection was just added: MAVSDK's first heartbeat goes out before the raw-bytes
    subscription is connected (it cannot be subscribed earlier), so its 'Sending message failed'
    within the next second is expected."""
    _state["raw_added"] = (clock, clock())


def _expected_send_failure() -> bool:
    ra = _state["raw_added"]
    return ra is not None and ra[0]() - ra[1] < 1.0


def _mavsdk_log(level, message, file, line) -> bool:
    """MAVSDK's log callback (any of its threads): to the Python logger, never to stdout."""
    try:
        lvl = _LOG_LEVELS.get(int(level), logging.INFO)
        if lvl >= logging.WARNING and (any(n in message for n in _EXPECTED_NOISE) or (
                "Sending message failed" in message and _expected_send_failure())):
            lvl = logging.DEBUG
        log.log(lvl, "%s (%s:%s)", message, file, line)
    except Exception:  # noqa: BLE001 - never raise into MAVSDK
        pass
    return True  # MAVSDK prints nothing itself


def route_mavsdk_log(module: Any) -> bool:
    """Install _mavsdk_log once per process. False when the module has no log_subscribe (then
    MAVSDK keeps printing)."""
    if _state["routed"]:
        return True
    sub = getattr(module, "log_subscribe", None)
    if sub is None:
        return False
    try:
        sub(_mavsdk_log)
    except Exception:  # noqa: BLE001
        return False
    _state["routed"] = True
    return True
