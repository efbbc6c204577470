"""Who is the vehicle: HEARTBEAT filtering, identification (dialect.identify), mode decoding and
the one rule for other systems on the wire. Shared by every link; pure, no I/O.

The first HEARTBEAT from an autopilot (not a GCS, companion, gimbal, ADS-B receiver or camera,
and not MAV_AUTOPILOT_INVALID) whose system id is `expected_sysid` (any, when None) identifies
the vehicle: its (system, component) is then the only source whose results, parameters and
telemetry the link accepts. Everything else is counted as foreign and reported once per source
in `warnings`.
"""

from __future__ import annotations

from offboard.dialect import (MAV_AUTOPILOT_INVALID, MAV_MODE_FLAG_SAFETY_ARMED, Dialect, by_name,
                              identify)
from offboard.link.base import LinkStats, VehicleInfo

MAV_TYPE_GCS = 6
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_TYPE_GIMBAL = 26
MAV_TYPE_ADSB = 27
MAV_TYPE_CAMERA = 30
NOT_A_VEHICLE = frozenset({MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER, MAV_TYPE_GIMBAL, MAV_TYPE_ADSB,
                           MAV_TYPE_CAMERA})

# what on_heartbeat found
NEW = "new"            # this heartbeat identified the vehicle
OWN = "own"            # the identified vehicle's heartbeat
IGNORED = "ignored"    # not ours (counted as foreign)


class Identity:
    """The identified vehicle and its current mode, from its HEARTBEATs.

    force_autopilot: 'px4' | 'ardupilot' to use that dialect whatever the heartbeat says
    (None: dialect.identify(heartbeat.autopilot)). expected_sysid: refuse any other system.
    """

    def __init__(self, stats: LinkStats, force_autopilot: str | None = None,
                 expected_sysid: int | None = None):
        self.stats = stats
        self.force_autopilot = force_autopilot
        self.expected_sysid = expected_sysid
        self.info: VehicleInfo | None = None
        self.dialect: Dialect | None = None
        self.base_mode = 0
        self.custom_mode: int | None = None
        self.mode_name: str | None = None
        self.warnings: list[str] = []
        self._warned: set[tuple[int, int]] = set()

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    def is_own(self, sysid: int, compid: int) -> bool:
        """True for the identified vehicle's (system, component); False before identification."""
        info = self.info
        return info is not None and sysid == info.system_id and compid == info.component_id

    def foreign(self, sysid: int, compid: int, what: str) -> None:
        """Count a message from another source; say so once per (system, component)."""
        self.stats.foreign += 1
        key = (sysid, compid)
        if key not in self._warned and len(self._warned) < 32:
            self._warned.add(key)
            mine = (f"; the vehicle is system {self.info.system_id} component {self.info.component_id}"
                    if self.info is not None else "")
            self.warnings.append(f"another system on the link (system {sysid} component {compid}, {what}): "
                                 f"ignored{mine}")

    def on_heartbeat(self, sysid: int, compid: int, autopilot: int, mav_type: int, base_mode: int,
                     custom_mode: int) -> str:
        """NEW, OWN or IGNORED; updates the mode and armed state for the vehicle's own."""
        if self.info is None:
            if autopilot == MAV_AUTOPILOT_INVALID or mav_type in NOT_A_VEHICLE:
                self.foreign(sysid, compid, f"MAV_TYPE {mav_type}, not an autopilot")
                return IGNORED
            if self.expected_sysid is not None and sysid != self.expected_sysid:
                self.foreign(sysid, compid, f"not the expected system {self.expected_sysid}")
                return IGNORED
            dialect = by_name(self.force_autopilot) if self.force_autopilot else identify(autopilot)
            if dialect is None:
                self.foreign(sysid, compid, f"MAV_AUTOPILOT {autopilot}, an autopilot we cannot fly")
                return IGNORED
            self.dialect = dialect
            self.info = VehicleInfo(dialect.name, sysid, compid, mav_type)
            found = NEW
        elif not self.is_own(sysid, compid):
            self.foreign(sysid, compid, "heartbeat")
            return IGNORED
        else:
            found = OWN
        self.base_mode = int(base_mode)
        self.custom_mode = int(custom_mode)
        self.mode_name = self.dialect.mode_name(int(custom_mode))
        return found

    def mode_is(self, generic: str, extra: dict[str, frozenset[str]] | None = None) -> bool:
        """Is the vehicle in the generic mode (dialect.mode_names, plus a link's `extra` names)?"""
        d = self.dialect
        if d is None or self.mode_name is None:
            return False
        return d.mode_is(generic, self.mode_name) or (extra is not None and self.mode_name in extra.get(generic, ()))


class IdentityViews:
    """The VehicleLink state views every link reads the same way from its `ident` (Identity),
    `asm` (assembly.SampleAssembler) and its last-heard times (driving clock, s); a mixin."""

    ident: Identity
    _last_rx_s: float | None
    _last_hb_s: float | None

    @property
    def last_rx_s(self) -> float | None:
        """When the vehicle was last heard (any of its messages)."""
        return self._last_rx_s

    @property
    def last_heartbeat_s(self) -> float | None:
        return self._last_hb_s

    @property
    def info(self) -> VehicleInfo | None:
        return self.ident.info

    @property
    def dialect(self) -> Dialect | None:
        return self.ident.dialect

    @property
    def warnings(self) -> list[str]:
        return self.ident.warnings

    @property
    def mode_name(self) -> str | None:
        return self.ident.mode_name

    @property
    def armed(self) -> bool:
        return self.ident.armed

    @property
    def last_drop_reason(self) -> str:
        return self.asm.last_drop_reason  # type: ignore[attr-defined]
