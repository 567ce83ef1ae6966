"""Shockbench command-line tools: one `shockbench` command, a module per subcommand."""
