"""`qpicar launch sim|eval|car [name:=value ...]`: a whole graph, one process per node, like `ros2 launch`."""
import argparse
import shlex
import signal
import sys

from qpicar_ros.core import graphs
from qpicar_ros.ros import launcher

EPILOG = """\
arguments:
  node.param:=value   set a parameter of one node (e.g. agent.learn:=false, sim.seed:=3)
  param:=value        set it on every node whose config declares it (e.g. seed:=3)
  namespace:=/car1    put every node (and so every topic) under a namespace

graphs:
  sim    train in the simulator: sim (lockstep), discretiser, recovery, agent; use_sim_time except the sim
  eval   the same with agent.learn:=false: greedy evaluation of the agent's checkpoint
  car    the real car: hardware, discretiser, recovery, agent, wall-clock time

Ctrl-C (or SIGTERM) stops every node (SIGINT first, so the agent saves its checkpoint); if one node exits,
the others are stopped too. Exit code 0 after a clean stop, 1 if a node failed (or could not save its
files), 2 for bad arguments."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "launch", help="start a whole graph (sim | eval | car)", description=__doc__, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("graph", choices=sorted(graphs.GRAPHS), help="which graph")
    p.add_argument("assignments", nargs="*", metavar="name:=value", help="parameters and launch arguments")
    p.add_argument("--dry-run", action="store_true", help="print each node's command and parameters, start nothing")
    p.add_argument("--no-prefix", action="store_true", help="do not prefix output lines with the node name")
    p.add_argument("--stop-timeout", type=float, default=10.0, metavar="S",
                   help="seconds each node gets to exit after SIGINT before SIGTERM (default 10)")
    p.set_defaults(func=run)


def run(args) -> int:
    try:
        specs = graphs.graph_for(args.graph, args.assignments)
        overrides, launch_args = graphs.parse_assignments(args.assignments, specs)
        if args.dry_run:
            return _dry_run(specs, overrides, launch_args)
        handle = launcher.launch_graph(
            specs, overrides, log_prefix=not args.no_prefix, namespace=launch_args.get("namespace", "")
        )
    except (ValueError, FileNotFoundError) as e:
        print(f"qpicar launch: {e}", file=sys.stderr)
        return 2
    # SIGTERM (e.g. from a service manager) ends the graph like Ctrl-C does; so does SIGINT, even inherited ignored.
    launcher.restore_sigint()
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        while not handle.wait(timeout=0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        handle.stop(timeout=args.stop_timeout)
        signal.signal(signal.SIGTERM, previous)
    # Any node ending badly fails the launch: one that exited on its own, one whose final save failed
    # (node_runner exits 1), one that had to be killed.
    failed = {name: code for name, code in handle.returncodes.items() if code != 0}
    if failed:
        print(f"qpicar launch: not a clean stop: {', '.join(f'{n} exit {c}' for n, c in failed.items())}",
              file=sys.stderr)
    return 1 if failed else 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _dry_run(specs, overrides, launch_args) -> int:
    namespace = launcher.normalise_namespace(launch_args.get("namespace", ""))
    for spec in specs:
        params = graphs.node_parameters(spec, overrides.get(spec.name))
        print(shlex.join(launcher.node_command(spec, f"{spec.name}.yaml", namespace)))
        print(f"# {spec.name}.yaml:")
        print(launcher.params_yaml(spec, params, namespace))
    return 0
