"""Moved to sitl/harness/ideal.py (the harness, not the vehicle). Temporary re-export for
branches that still import `sitl.ideal`; delete at merge."""

from sitl.harness.ideal import *  # noqa: F401,F403
from sitl.harness.ideal import IdealLoop, Trace, start_attitude  # noqa: F401
