"""What MAVSDK has no plugin for, through MavlinkDirect: the simulator's ground truth
(HIL_STATE_QUATERNION / SIM_STATE), GPS_GLOBAL_ORIGIN and RC_CHANNELS. The callbacks (MAVSDK's
thread) keep the newest fields of each message; the caller's thread decodes them with the same
TruthTracker the pymavlink link uses."""

from __future__ import annotations

import json
import threading
import types

from offboard.link.truth import TruthTracker

MESSAGES = ("HIL_STATE_QUATERNION", "SIM_STATE", "GPS_GLOBAL_ORIGIN", "RC_CHANNELS")


class Extras:
    def __init__(self, clock):
        self.clock = clock
        self.truth = TruthTracker()
        self.rc_present = False
        self.rc_input: tuple[int, int, tuple[int, ...]] | None = None   # (chancount, rssi, raw us)
        self._lock = threading.Lock()
        self._new: dict[str, tuple] = {}   # name -> (fields, sysid, compid, t_host)

    def callback(self, msg, _ud=None) -> None:
        """MAVSDK's thread: keep the newest fields of this message. Never raises."""
        try:
            item = (json.loads(msg.fields_json), int(msg.system_id), int(msg.component_id), self.clock())
            with self._lock:
                self._new[str(msg.message_name)] = item
        except Exception:  # noqa: BLE001
            pass

    def subscribe(self, direct) -> None:
        for name in MESSAGES:
            direct.subscribe_message(name, self.callback)

    def apply(self, is_own, newest_t_s: float | None, pos_ned_m) -> None:
        """Caller's thread: decode what came from the vehicle (is_own(sysid, compid))."""
        with self._lock:
            new, self._new = self._new, {}
        for name, (f, sysid, compid, t_host) in new.items():
            if not is_own(sysid, compid):
                continue
            try:
                m = types.SimpleNamespace(**f)
                if name == "GPS_GLOBAL_ORIGIN":
                    self.truth.on_origin(m.latitude, m.longitude, m.altitude)
                elif name == "HIL_STATE_QUATERNION":
                    self.truth.on_hil_state_quaternion(m, t_host, pos_ned_m)
                elif name == "SIM_STATE" and newest_t_s is not None:
                    self.truth.on_sim_state(m, newest_t_s, t_host, pos_ned_m)
                elif name == "RC_CHANNELS":
                    self.rc_present = int(m.chancount) > 0 and int(m.rssi) > 0
                    self.rc_input = (int(m.chancount), int(m.rssi),
                                     tuple(int(getattr(m, f"chan{i}_raw", 0)) for i in range(1, 19)))
            except Exception:  # noqa: BLE001 - a malformed message is dropped
                pass
