"""Moved to sitl/harness/missions.py (the harness, not the vehicle). Temporary re-export for
branches that still import `sitl.missions`; delete at merge."""

from sitl.harness.missions import GRID_STARTS, STANDARD_START, MissionResult, fly_mission  # noqa: F401
