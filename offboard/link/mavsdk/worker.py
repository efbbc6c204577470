"""Blocking MAVSDK calls (Param get/set, Action.takeoff) on one worker thread, never on the tick.

Each job reports through Requests.post (resolved on the caller's thread). Parameters: MAVSDK's
Param plugin knows each parameter's type (it answers WRONG_TYPE for the other), so a get or set
tries float then int; a set is read back, and a safety parameter that reads back wrong raises
ParamNotApplied inside the job, which resolves prepare_offboard's Pending FAILED naming it.
`ChangedParams` is the one record of what prepare_offboard changed, shared by the worker
(which writes it) and restore_params (which takes it) under a lock.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any

from offboard.dialect import ParamCheck
from offboard.errors import ParamNotApplied
from offboard.link.base import Pending
from offboard.link.mavsdk.convert import mav_result
from offboard.link.params import same_value
from offboard.link.requests import Requests
from offboard.link.results import Result


def _wrong_type(exc: BaseException) -> bool:
    return "WRONG_TYPE" in str(getattr(exc, "result", exc)) or "WRONG_TYPE" in repr(exc)


class ChangedParams:
    """name -> the value before prepare_offboard changed it; thread-safe."""

    def __init__(self):
        self._lock = threading.Lock()
        self._values: dict[str, float] = {}

    def record(self, name: str, value: float) -> None:
        with self._lock:
            self._values.setdefault(name, value)

    def take(self) -> list[tuple[str, float]]:
        """Everything recorded, cleared in the same step (restored exactly once)."""
        with self._lock:
            items = list(self._values.items())
            self._values.clear()
        return items

    def snapshot(self) -> dict[str, float]:
        with self._lock:
            return dict(self._values)


class ParamWorker:
    """One daemon thread running submitted jobs in order; `params` is updated under `lock`."""

    def __init__(self, requests: Requests, lock: threading.Lock, params: dict[str, float]):
        self.requests = requests
        self.lock = lock
        self.params = params
        self.changed = ChangedParams()
        self.plugin: Any = None          # MAVSDK Param, set once attached
        self.closed = False
        self._jobs: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="mavsdk-link-worker", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            try:
                job()
            except Exception:  # noqa: BLE001 - a job reports through its Pending; never kill the worker
                pass

    def submit(self, fn: Callable[[], None]) -> bool:
        if self.closed:
            return False
        self._jobs.put(fn)
        return True

    def close(self) -> None:
        self.closed = True
        self._jobs.put(None)
        self._thread.join(timeout=5.0)  # a blocking Param call must not outlive the plugins

    # ------------------------------------------------------------------ blocking (worker thread)
    def get(self, name: str) -> float:
        prm = self.plugin
        try:
            v = float(prm.get_param_float(name))
        except Exception as exc:  # noqa: BLE001
            if not _wrong_type(exc):
                raise
            v = float(prm.get_param_int(name))
        with self.lock:
            self.params[name] = v
        return v

    def set(self, name: str, value: float) -> None:
        prm = self.plugin
        try:
            prm.set_param_float(name, float(value))
        except Exception as exc:  # noqa: BLE001
            if not _wrong_type(exc):
                raise
            prm.set_param_int(name, int(round(value)))

    def apply_checks(self, checks: tuple[ParamCheck, ...]) -> dict[str, float]:
        """Read each parameter, fix it if needed, read it back; ParamNotApplied names the first
        that is not right afterwards."""
        good: dict[str, float] = {}
        for c in checks:
            v = self.get(c.name)
            if not c.is_ok(v):
                self.changed.record(c.name, v)  # restored at the end
                want = c.fixed(v)
                try:
                    self.set(c.name, want)
                except Exception as exc:  # noqa: BLE001
                    raise ParamNotApplied(f"{c.name} not applied: MAVSDK {exc}", c.name) from None
                v = self.get(c.name)
                if not c.is_ok(v) or not same_value(v, want):
                    raise ParamNotApplied(f"{c.name} not applied: reads {v:g} after setting {want:g}", c.name)
            good[c.name] = v
        return good

    # ------------------------------------------------------------------ jobs (caller's thread)
    def prepare(self, pend: Pending, checks: tuple[ParamCheck, ...]) -> None:
        def job() -> None:
            try:
                good = self.apply_checks(checks)
                self.requests.post(pend, Result.ACCEPTED, ", ".join(f"{k}={v:g}" for k, v in good.items()))
            except ParamNotApplied as exc:
                self.requests.post(pend, Result.FAILED, str(exc))
            except Exception as exc:  # noqa: BLE001
                self.requests.post(pend, Result.FAILED, f"MAVSDK {exc}")
        self.submit(job)

    def takeoff(self, pend: Pending, action: Any, alt_m: float) -> None:
        """Action.set_takeoff_altitude then Action.takeoff (both block)."""
        def job() -> None:
            try:
                action.set_takeoff_altitude(float(alt_m))
                action.takeoff()
                self.requests.post(pend, Result.ACCEPTED, "")
            except Exception as exc:  # noqa: BLE001
                self.requests.post(pend, mav_result(getattr(exc, "result", "FAILED")), f"MAVSDK {exc}")
        self.submit(job)

    def request(self, name: str) -> None:
        def job() -> None:
            try:
                self.get(name)
            except Exception:  # noqa: BLE001 - the runtime asks again
                pass
        self.submit(job)

    def restore(self) -> list[str]:
        """Queue setting back what prepare changed; the names known now. The job takes the
        record when it runs, on this thread, after any prepare queued before it: what that
        prepare changes is restored too (no race with the record)."""
        names = list(self.changed.snapshot())

        def job() -> None:
            for name, value in self.changed.take():
                try:
                    self.set(name, value)
                except Exception:  # noqa: BLE001
                    pass
        self.submit(job)
        return names
