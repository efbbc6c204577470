"""The pymavlink link over real loopback sockets to the SITL's socket servers (PX4 layout: UDP;
ArduPilot layout: TCP). Needs no mavsdk. Bounded: each stops after a few seconds of wall time."""

from __future__ import annotations

import time

import pytest

from offboard.link.pymavlink_link import PymavlinkLink
from offboard.link.transport import open_transport
from sitl.harness.loopback import free_port

pytestmark = pytest.mark.realtime


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_identifies_streams_and_answers_over_loopback(autopilot):
    from sitl.server import serve

    port = free_port("udp" if autopilot == "px4" else "tcp")
    # the ArduPilot EKF's boot wait (40 s) is not the subject: position from the start
    server = serve(autopilot, port=port, **({"boot_position_delay_s": 0.0} if autopilot == "ardupilot" else {}))
    url = f"udpin:127.0.0.1:{port}" if autopilot == "px4" else f"tcp:127.0.0.1:{port}"
    link = PymavlinkLink(open_transport(url))
    obs, asked, pend = [], False, None
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 6.0 and not (len(obs) > 50 and pend is not None and pend.done):
            now = time.monotonic()
            link.wait_readable(0.01)
            obs += link.poll(now)
            link.service(now)
            if link.info is not None and not asked:
                link.request_telemetry(50.0, now)
                pend = link.set_mode("hold", now)
                asked = True
    finally:
        link.close()
        server.stop()
    assert link.dialect is not None and link.dialect.name == autopilot
    assert len(obs) > 50 and all(o.t_host_s is not None for o in obs)
    assert pend is not None and pend.ok, pend.describe() if pend else "never identified"
