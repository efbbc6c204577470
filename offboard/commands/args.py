"""Old import path of parse_vec3: the helpers now live in offboard/commands/common.py."""

from offboard.commands.common import parse_vec3

__all__ = ["parse_vec3"]
