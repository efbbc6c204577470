"""Old import path (kept until the merge): these helpers moved to offboard/commands/common.py."""

from offboard.commands.common import (Progress, add_common_arguments, close_recorder, open_recorder,  # noqa: F401
                                      print_summary, write_json)
