"""`qpicar`: the everyday ROS 2 workflow on a machine without ros2cli (msg_notes/cli.md)."""
import argparse
import importlib
from importlib import metadata

# One module per subcommand, each with register(subparsers): the car's own here; every other package's (the lab's,
# sim_bridge/commands/) found through the entry-point group COMMAND_GROUP of its setup.py, as ros2cli finds its
# verbs, so the car side never names the lab.
COMMANDS = (
    "qpicar_ros.cli.commands.run",
    "qpicar_ros.cli.commands.launch",
    "qpicar_ros.cli.commands.echo",
    "qpicar_ros.cli.commands.topics",
    "qpicar_ros.cli.commands.record",
    "qpicar_ros.cli.commands.hardware_check",
)
COMMAND_GROUP = "qpicar.commands"


def command_modules() -> list:
    """The modules of every subcommand: COMMANDS, then the group's entry points by name."""
    modules = [importlib.import_module(name) for name in COMMANDS]
    return modules + [ep.load() for ep in sorted(metadata.entry_points(group=COMMAND_GROUP), key=lambda e: e.name)]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qpicar", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in command_modules():
        module.register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args) or 0

