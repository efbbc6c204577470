"""Free loopback ports for the tests and tools that start real-time servers (127.0.0.1 only).

    from sitl.harness.loopback import free_port
    port = free_port("udp")     # serve("px4", port=port), `sim --link udp --port`, udpin:127.0.0.1:port
    port = free_port("tcp")     # serve("ardupilot", port=port), tcp:127.0.0.1:port

A UDP port comes with the port PX4_LOCAL_OFFSET (40) above it free too: the simulator's UDP
layout sends from port + 40 to port (sitl.harness.commands.ports.layout), so either use is
safe. Best effort, as any free-port probe: the port was free when returned, and another
process could take it before it is bound (rare: the OS hands ephemeral ports out in turn).
"""

from __future__ import annotations

import socket

from sitl.harness.commands.ports import PX4_LOCAL_OFFSET

HOST = "127.0.0.1"
_KINDS = {"udp": socket.SOCK_DGRAM, "tcp": socket.SOCK_STREAM}


def free_port(proto: str = "udp", tries: int = 50) -> int:
    """A port on 127.0.0.1 that `proto` ('udp' | 'tcp') can bind now (for 'udp', port + 40
    as well). RuntimeError after `tries` ports the OS offered did not fit."""
    kind = _KINDS[proto]
    for _ in range(tries):
        with socket.socket(socket.AF_INET, kind) as s:
            s.bind((HOST, 0))
            port = s.getsockname()[1]
            if proto == "tcp":
                return port
            if port + PX4_LOCAL_OFFSET > 65535:
                continue
            with socket.socket(socket.AF_INET, kind) as above:
                try:
                    above.bind((HOST, port + PX4_LOCAL_OFFSET))
                except OSError:
                    continue
                return port
    raise RuntimeError(f"no free {proto.upper()} port on {HOST} after {tries} tries")
