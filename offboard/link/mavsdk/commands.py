"""Commands through MAVSDK: COMMAND_LONG over MavlinkDirect (its COMMAND_ACK's MAV_RESULT is
the answer) and the result callbacks of Action / Offboard, all posted to Requests from
MAVSDK's thread and resolved on the caller's."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from offboard.link.base import Pending, VehicleInfo
from offboard.link.mavsdk.convert import mav_result
from offboard.link.requests import Requests
from offboard.link.results import Result


class Commands:
    def __init__(self, requests: Requests, plugins: Callable[[], dict[str, Any]],
                 classes: Callable[[], dict[str, Any]]):
        self.requests = requests
        self.plugins = plugins
        self.classes = classes

    def resolver(self, pend: Pending, what: str = "") -> Callable:
        """A MAVSDK result callback (its thread) that posts (pend, Result, message)."""
        def cb(result, *_rest) -> None:
            name = getattr(result, "name", str(result))
            self.requests.post(pend, mav_result(result), f"MAVSDK {what}{name}" if name != "SUCCESS" else "")
        return cb

    def command(self, command: int, params: tuple[float, ...], pend: Pending | None,
                info: VehicleInfo | None) -> None:
        """COMMAND_LONG to the identified vehicle (1/1 before); pend resolved by its ACK."""
        MavlinkMessage = self.classes()["MavlinkMessage"]  # noqa: N806
        p = list(params) + [0.0] * (7 - len(params))
        ts, tc = (info.system_id, info.component_id) if info else (1, 1)
        fields = {"target_system": ts, "target_component": tc, "command": command, "confirmation": 0,
                  **{f"param{i + 1}": float(v) for i, v in enumerate(p)}}
        msg = MavlinkMessage("COMMAND_LONG", 0, 0, ts, tc, json.dumps(fields))

        def cb(result, ack, *_):
            if pend is None:
                return
            if getattr(result, "name", "") != "SUCCESS":
                self.requests.post(pend, mav_result(result), f"MAVSDK {getattr(result, 'name', result)}")
                return
            try:
                r = Result.from_mav(int(json.loads(ack.fields_json)["result"]))
            except Exception:  # noqa: BLE001
                r = Result.FAILED
            self.requests.post(pend, r, "")
        self.plugins()["direct"].send_command_async(msg, cb)
