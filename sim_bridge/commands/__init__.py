"""`qpicar` subcommands that drive the simulator (qpicar_ros/cli.py lists them by module path)."""
