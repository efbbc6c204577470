"""Installing and giving back process signal handlers, for the runner and the command shells.

Handlers can only be set from the main thread (Python's rule); elsewhere nothing is installed
and the caller's loop sees Python's own KeyboardInterrupt. Never raises: a signal this platform
lacks, or one Python refuses, is skipped.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterable
from typing import Any


def install(names: Iterable[str], handler: Any) -> dict:
    """Set `handler` (a callable or signal.SIG_IGN) for each signal named (main thread only);
    returns {signal: previous handler} for restore()."""
    old: dict = {}
    if threading.current_thread() is not threading.main_thread():
        return old
    for name in names:
        sig = getattr(signal, name, None)
        if sig is not None:
            try:
                old[sig] = signal.signal(sig, handler)
            except (ValueError, OSError):
                pass
    return old


def restore(old: dict) -> None:
    """Give back the handlers install() replaced."""
    for sig, handler in old.items():
        try:
            signal.signal(sig, handler)
        except (ValueError, OSError, TypeError):
            pass
