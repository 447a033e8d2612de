"""`qpicar` subcommands that drive the simulator (qpicar_ros/cli/main.py lists them by module path)."""
