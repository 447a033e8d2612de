"""`qpicar`: the everyday ROS 2 workflow on a machine without ros2cli (msg_notes/cli.md)."""
import argparse
import importlib
import sys

# One module per subcommand under qpicar_ros/commands, each with register(subparsers).
COMMANDS = ("run", "launch", "echo", "topics", "record", "report", "experiment", "hardware_check")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qpicar", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"qpicar_ros.commands.{name}").register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args) or 0


if __name__ == "__main__":
    sys.exit(main())
