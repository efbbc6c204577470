"""Request results as an enum, the link's own verdicts negative, typed errors."""

from __future__ import annotations

import pytest

from offboard.link.base import Pending
from offboard.link.requests import Requests
from offboard.link.results import Result

pytestmark = pytest.mark.unit


def test_result_values_and_mapping():
    assert [r.value for r in Result if not r.ours] == list(range(7))       # MAV_RESULT 0..6
    assert {Result.TIMEOUT, Result.NO_VEHICLE, Result.SUPERSEDED} == {r for r in Result if r.ours}
    assert Result.from_mav(2) is Result.DENIED and Result.from_mav(99) is Result.FAILED


def test_pending_resolves_once_and_times_out_on_host_time():
    p = Pending("arm", 10.0, 1.5)
    assert not p.done and p.describe() == "arm: pending"
    assert not p.expire(11.4, "no ack") and p.expire(11.6, "no COMMAND_ACK")
    assert p.result is Result.TIMEOUT and p.describe() == "arm: TIMEOUT (no COMMAND_ACK)"
    p.resolve(0)                                                            # a late answer changes nothing
    assert p.result is Result.TIMEOUT and not p.ok
    ok = Pending("mode", 0.0)
    ok.resolve(Result.ACCEPTED)
    assert ok.done and ok.ok


def test_requests_supersede_answer_and_post_from_another_thread():
    r = Requests()
    a = r.add(Pending("a", 0.0), ("cmd", 176))
    b = r.add(Pending("b", 0.0), ("cmd", 176))
    assert a.result is Result.SUPERSEDED and not b.done
    assert r.answer(("cmd", 176), 5) is None and not b.done                 # IN_PROGRESS is not an answer
    assert r.answer(("cmd", 176), 1) is b and b.result is Result.TEMPORARILY_REJECTED
    c = r.add(Pending("c", 0.0, 1.0), None, "no answer through X")
    r.post(c, Result.DENIED, "refused")
    assert not c.done
    r.apply()
    assert c.result is Result.DENIED and c.message == "refused"
    d = r.add(Pending("d", 0.0, 1.0), None, "nothing came")
    assert r.expire(2.0) == [d] and d.message == "nothing came"
