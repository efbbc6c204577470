"""One module per `offboard` subcommand: add_arguments(parser) and run(args) -> int."""
