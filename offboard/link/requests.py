"""Pending requests, written once for every link: one outstanding request per key (a MAV_CMD
id, a parameter name, ...), a newer one SUPERSEDES the older, answers resolve them, and
`expire(now_s)` times them out on host time (the driving clock's now_s).

Answers produced on another thread (MAVSDK's callbacks, its worker) are `post`ed to a queue
and applied on the caller's thread by `apply()`, so a Pending only ever changes on the thread
that polls the link.
"""

from __future__ import annotations

import collections
from typing import Hashable

from offboard.link.base import Pending
from offboard.link.results import Result


class Requests:
    def __init__(self, keep: int = 64):
        self._by_key: dict[Hashable, Pending] = {}
        self._loose: collections.deque[Pending] = collections.deque(maxlen=keep)
        self._posted: collections.deque = collections.deque()  # (pend, result, message); thread-safe appends
        self._timeout_msg: dict[int, str] = {}

    def add(self, pend: Pending, key: Hashable | None = None, timeout_message: str = "no answer") -> Pending:
        """Track pend (keyed: the older request with the same key is SUPERSEDED)."""
        if key is not None:
            old = self._by_key.get(key)
            if old is not None and not old.done:
                old.resolve(Result.SUPERSEDED, "a newer request replaced it")
            self._by_key[key] = pend
        else:
            self._loose.append(pend)
        self._timeout_msg[id(pend)] = timeout_message
        if len(self._timeout_msg) > 512:  # forget the messages of long-finished requests
            live = {id(p) for p in self.live()}
            self._timeout_msg = {k: v for k, v in self._timeout_msg.items() if k in live}
        return pend

    def answer(self, key: Hashable, result: int, message: str = "") -> Pending | None:
        """Resolve the request under key (IN_PROGRESS is not an answer yet); the Pending or None."""
        pend = self._by_key.get(key)
        if pend is None or pend.done or int(result) == Result.IN_PROGRESS:
            return None
        pend.resolve(Result.from_mav(result) if not isinstance(result, Result) else result, message)
        return pend

    def post(self, pend: Pending, result: int, message: str = "") -> None:
        """From any thread: resolve pend on the caller's thread at the next apply()."""
        self._posted.append((pend, result, message))

    def apply(self) -> None:
        while self._posted:
            pend, result, message = self._posted.popleft()
            pend.resolve(result, message)

    def live(self) -> list[Pending]:
        return [p for p in list(self._by_key.values()) + list(self._loose) if not p.done]

    def expire(self, now_s: float) -> list[Pending]:
        """TIMEOUT every request older than its timeout_s; returns those that just expired."""
        return [p for p in self.live() if p.expire(now_s, self._timeout_msg.get(id(p), "no answer"))]
