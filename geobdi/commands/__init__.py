"""The command modules of `geobdi`, one per subcommand."""
