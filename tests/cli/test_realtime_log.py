"""A real-time flight's log (loopback UDP against the SITL server) plots on one clock: every
event inside the samples' span, in order, the failsafe where the fault started; and a port in
use is named with what holds it."""

from __future__ import annotations

import json
import os
import socket

import pytest

from offboard.cli import main
from sitl.harness.loopback import free_port

pytestmark = pytest.mark.realtime


def test_realtime_sim_log_plots_on_the_vehicle_clock(tmp_path, capsys):
    from offboard.logs.plot import _time_span, series_from_own_log
    from offboard.logs.reader import OwnLog

    log = tmp_path / "log"
    fault_at_s = 3.0
    rc = main(["sim", "--link", "udp", "--port", str(free_port()), "--duration", "7", "--log", str(log),
               "--fault", f"target-loss@{fault_at_s:g}:1", "--json", str(tmp_path / "s.json"),
               "--plot", str(tmp_path / "p.png")])
    capsys.readouterr()
    assert rc in (0, 1) and (tmp_path / "p.png").stat().st_size > 10_000
    s = series_from_own_log(OwnLog(log))
    t0, t1 = s.obs_t[0], s.obs_t[-1]
    times = [t for t, _k, _x in s.events]
    assert times == sorted(times) and len(times) >= 5
    assert all(t0 - 0.5 <= t <= t1 + 0.5 for t in times), (t0, t1, s.events, s.notes)
    servo = next(t for t, k, x in s.events if x.endswith("-> servo"))
    fs = [t for t, k, _x in s.events if k == "fs"]
    timeout = json.loads((log / "flight.jsonl").read_text().split("\n", 1)[0])[1]["config"]["safety"][
        "target_timeout_s"]
    # the target-loss failsafe fires target_timeout_s after the fault began, on the same axis
    assert fs and servo + fault_at_s <= fs[0] <= servo + fault_at_s + timeout + 0.3, (servo, fs, s.notes)
    lo, hi = _time_span(s)
    assert t0 - 1.0 <= lo and hi <= t1 + 1.0  # the flight fills the axis


def test_a_port_in_use_names_the_port_and_its_holder(capsys):
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.bind(("127.0.0.1", 0))
    port = holder.getsockname()[1]
    try:
        rc = main(["fly", "--connect", f"udpin:127.0.0.1:{port}", "--camera", "virtual", "--target-ned", "0,0,0",
                   "--no-log", "--connect-timeout", "0.2"])
    finally:
        holder.close()
    err = capsys.readouterr().err
    assert rc == 2 and f"port {port}/udp is already in use" in err and "--port" in err
    assert f"pid {os.getpid()}" in err  # this test's own process holds it


def test_fly_json_dash_is_stdout_even_when_nothing_answers(capsys):
    rc = main(["fly", "--connect", f"udpin:127.0.0.1:{free_port()}", "--camera", "virtual", "--target-ned", "0,0,0",
               "--no-log", "--connect-timeout", "0.3", "--json", "-"])
    cap = capsys.readouterr()
    s = json.loads(cap.out)
    assert rc == 3 and s["outcome"] == "aborted:no-heartbeat" and "within 0.3 s" in s["message"]
    assert "outcome:" in cap.err  # the human line went to stderr
