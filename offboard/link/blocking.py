"""Blocking helpers over the non-blocking VehicleLink, for callers that must stop when a request
fails (a pre-flight check, a command-line tool, a test): they drive the link until the Pending
is answered and raise the typed error instead of returning a result to be inspected.

`step()` advances the world and returns the driving clock's now_s: in lockstep it steps the
simulated vehicle and feeds its bytes; in real time it waits a little (link.wait_readable) and
returns the runtime's clock. The helpers never read a clock themselves.
"""

from __future__ import annotations

from collections.abc import Callable

from offboard.errors import OffboardRejected, ParamNotApplied
from offboard.link.base import Pending
from offboard.link.results import Result


def drive(link, pend: Pending, step: Callable[[], float], timeout_s: float) -> Pending:
    """poll + service the link with step()'s now_s until pend is done or timeout_s has passed
    on that clock (then pend is TIMEOUT)."""
    now_s = start = step()
    while not pend.done:
        link.poll(now_s)
        link.service(now_s)
        if pend.done:
            break
        if now_s - start > timeout_s:
            pend.resolve(Result.TIMEOUT, f"no answer within {timeout_s:g} s")
            break
        now_s = step()
    return pend


def wait_ok(link, pend: Pending, step: Callable[[], float], timeout_s: float = 5.0) -> Pending:
    """drive, then OffboardRejected(result) unless ACCEPTED."""
    return drive(link, pend, step, timeout_s).raise_unless_ok()


def prepare_offboard(link, step: Callable[[], float], timeout_s: float = 8.0) -> str:
    """link.prepare_offboard until answered; ParamNotApplied naming the parameter when a safety
    parameter (offboard-loss timeout, GUID_OPTIONS) was not applied; the confirmation message."""
    now_s = step()
    pend = drive(link, link.prepare_offboard(now_s), step, timeout_s)
    if pend.ok:
        return pend.message
    if pend.result in (Result.NO_VEHICLE,):
        raise OffboardRejected(pend.describe(), pend.result)
    names = [c.name for c in link.dialect.offboard_param_checks(link.offboard_loss_timeout_s)] if link.dialect else []
    named = [n for n in names if n in pend.message] or names
    raise ParamNotApplied(f"safety parameter not applied: {pend.describe()}", named[0] if named else "")
