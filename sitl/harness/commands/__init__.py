"""The `offboard sim`, `offboard tune` and `offboard sitl` commands, registered in the
`offboard.commands` entry-point group (pyproject.toml): each module has `HELP`,
`add_arguments(parser)` and `run(args) -> int`."""
