"""Moved to sitl/harness/commands/sitl.py. Temporary re-export for `offboard.cli`'s command
table until it discovers commands through the `offboard.commands` entry points; delete at merge."""

from sitl.harness.commands.sitl import add_arguments, run  # noqa: F401
