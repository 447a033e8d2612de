"""`qpicar run <executable> [--ros-args ...]`: start one node, exactly as `ros2 run qpicar_ros <executable>`."""
import argparse
import os
import sys

from qpicar_ros.ros import launcher


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run", help="run one node of the package (like ros2 run qpicar_ros)", description=__doc__,
        epilog="example: qpicar run sim --ros-args -p mode:=lockstep -r __ns:=/car1\n"
               f"executables: {', '.join(sorted(launcher.executables()))}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("executable", help="node executable (sim, discretiser, recovery, agent, hardware)")
    p.add_argument("args", nargs=argparse.REMAINDER, help="passed to the node unchanged (e.g. --ros-args -p x:=1)")
    p.set_defaults(func=run)


def run(args) -> int:
    try:
        command = launcher.executable_command(args.executable)
    except launcher.UnknownExecutable as e:
        print(f"qpicar run: {e}", file=sys.stderr)
        return 1
    sys.stdout.flush()
    # Replace this process, as ros2 run does: signals and the exit code are the node's own.
    os.execv(command[0], [*command, *args.args])
