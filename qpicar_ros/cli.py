"""`qpicar`: the everyday ROS 2 workflow on a machine without ros2cli (msg_notes/cli.md)."""
import argparse
import importlib
import sys

# One module per subcommand, each with register(subparsers), imported by its full path: a command that drives
# the simulator lives in sim_bridge/commands/, since qpicar_ros never imports sim_bridge statically.
COMMANDS = (
    "qpicar_ros.commands.run",
    "qpicar_ros.commands.launch",
    "qpicar_ros.commands.echo",
    "qpicar_ros.commands.topics",
    "qpicar_ros.commands.record",
    "sim_bridge.commands.report",
    "sim_bridge.commands.experiment",
    "qpicar_ros.commands.hardware_check",
    "sim_bridge.commands.sweep",
    "sim_bridge.commands.calibrate",
    "sim_bridge.commands.evaluate",
    "sim_bridge.commands.train_policy",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qpicar", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        importlib.import_module(module).register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args) or 0


if __name__ == "__main__":
    sys.exit(main())
