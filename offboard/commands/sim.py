"""Moved to sitl/harness/commands/sim.py (the product never imports sitl). Temporary re-export
so `offboard.cli`'s command table keeps working until it discovers commands through the
`offboard.commands` entry points; delete at merge."""

from sitl.harness.commands.sim import add_arguments, run  # noqa: F401
