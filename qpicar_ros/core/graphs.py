"""The three graphs of the project, described once, without ROS.

`qpicar launch`, the launch files in launch/ and the experiment all build
their processes from GRAPHS, so there is one definition of each graph:

- sim:  train in the simulator (lockstep, so faster than real time);
- eval: greedy evaluation of a saved policy in the simulator (learn=false);
- car:  the real car (hardware driver instead of the simulator, wall time).

Parameters of a node, lowest priority first: its config/<executable>.yaml,
the graph's extra parameters (use_sim_time included), the caller's overrides.
"""
import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

PACKAGE = "qpicar_ros"


@dataclass(frozen=True)
class NodeSpec:
    """One node of a graph: run `executable` with config/<config> and `parameters` on top."""

    executable: str  # console script, as `ros2 run qpicar_ros <executable>`
    name: str  # node name (each node class fixes its own; used for parameters and output prefixes)
    config: str | None = None  # file name under config/
    parameters: dict = field(default_factory=dict)


# Lockstep runs the sim clock 50-100x faster than the wall: 0.5 simulated s is a few wall milliseconds, so a node
# descheduled that long on a busy machine would look like a dead sonar. Ten control periods are still far less
# than a human would notice on the real car, where the nodes' own 0.5 s default applies.
LOCKSTEP_STALE_TIMEOUT = 2.5  # s, simulated


def _sim_graph(learn: bool) -> tuple[NodeSpec, ...]:
    # The sim is the clock source and stamps with its world time; everyone else runs on /clock. Commands are
    # TwistStamped with the tick they answer, so the lockstep sim takes exactly one per tick (command.py).
    stamped = {"use_stamped_cmd_vel": True}
    # The sim's sonar/set carries the readings: the discretiser, recovery and agent take them from there, one message
    # a tick instead of seven (readings_from_set), and the sim sends a Range only to whoever subscribes it. The
    # agent reads sonars only with input=ranges or car; with levels the parameter does nothing.
    on_sim = {"use_sim_time": True, **stamped, "readings_from_set": True}
    sensing = {**on_sim, "stale_timeout": LOCKSTEP_STALE_TIMEOUT}
    # The state carries its set's readings of the state sonars: an input=car agent reads the state alone (one message
    # a tick, not two); a levels agent reads only its levels.
    agent = {**on_sim, "readings_from_state": True, **({} if learn else {"learn": False})}
    readers = (NodeSpec("discretiser", "discretiser", "discretiser.yaml", {**sensing, "readings_in_state": True}),
               NodeSpec("recovery", "recovery", "recovery.yaml", sensing))
    agent_node = NodeSpec("agent", "agent", "agent.yaml", agent)
    # Tick 0 once the agent publishes cmd_vel and the sensing nodes read sonar/set: no timeout tick before it.
    hold = {"hold_for_commander": agent_node.name, "hold_for_readers": [r.name for r in readers]}
    return (NodeSpec("sim", "sim", "sim.yaml", {"mode": "lockstep", **hold, **stamped}), *readers, agent_node)


GRAPHS: dict[str, tuple[NodeSpec, ...]] = {
    "sim": _sim_graph(learn=True),
    "eval": _sim_graph(learn=False),
    "car": (
        NodeSpec("hardware", "hardware", "hardware.yaml"),
        NodeSpec("discretiser", "discretiser", "discretiser.yaml"),
        NodeSpec("recovery", "recovery", "recovery.yaml"),
        NodeSpec("agent", "agent", "agent.yaml"),
    ),
}


# `record:=true` adds this node to any graph: every topic to MCAP (recorder.output:=FILE.mcap).
RECORDER = NodeSpec("recorder", "recorder", "recorder.yaml")


def graph_for(name: str, items=()) -> tuple[NodeSpec, ...]:
    """The graph `name`, with the recorder if the command-line `items` hold record:=true."""
    values = [i.partition(":=")[2] for i in items if i.partition(":=")[0] == "record"]
    try:
        record = bool(values) and yaml.safe_load(values[-1] or "false") is True
    except yaml.YAMLError as e:
        raise ValueError(f"bad value in record:={values[-1]}: {e}") from None
    if not record:
        return graph(name)
    # A recording from tick 0: the lockstep sim holds its first tick until the recorder subscribes (sim_node).
    held = tuple(replace(s, parameters={**s.parameters, "hold_for_recorder": True}) if s.name == "sim" else s
                 for s in graph(name))
    return held + (RECORDER,)


def graph(name: str) -> tuple[NodeSpec, ...]:
    try:
        return GRAPHS[name]
    except KeyError:
        raise ValueError(f"unknown graph {name!r}: choose one of {', '.join(GRAPHS)}") from None


def config_dir() -> Path:
    """config/ of the code that is running: the source tree, else the installed share directory."""
    source = Path(__file__).resolve().parents[2]
    if (source / "package.xml").is_file() and (source / "config").is_dir():
        return source / "config"
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return Path(get_package_share_directory(PACKAGE)) / "config"
        except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset
            pass
    except ImportError:
        pass
    return Path(sys.prefix) / "share" / PACKAGE / "config"  # pip install of the wheel


def config_parameters(spec: NodeSpec, directory: str | os.PathLike | None = None) -> dict:
    """The `ros__parameters` of `spec.name` in its config YAML ({} if the node has no config)."""
    if spec.config is None:
        return {}
    path = Path(directory or config_dir()) / spec.config
    if not path.is_file():
        raise FileNotFoundError(f"config file of node {spec.name!r} not found: {path}")
    data = yaml.safe_load(path.read_text()) or {}
    for key in (spec.name, "/" + spec.name, "/**/" + spec.name, "/**"):
        section = data.get(key)
        if isinstance(section, dict):
            return dict(section.get("ros__parameters") or {})
    raise ValueError(f"{path}: no '{spec.name}: ros__parameters:' section")


def node_parameters(spec: NodeSpec, overrides: dict | None = None, directory=None) -> dict:
    """Every parameter `spec` starts with: config YAML, then the graph's, then `overrides` (param -> value)."""
    return {**config_parameters(spec, directory), **spec.parameters, **(overrides or {})}


def parse_assignments(items, specs) -> tuple[dict[str, dict], dict[str, str]]:
    """Split `name:=value` command-line items into per-node parameters and launch arguments.

    `node.param:=v` sets `param` on that node; `param:=v` sets it on every node
    of the graph whose config or graph entry declares it (so `use_sim_time:=...`
    never reaches the sim, the clock source); `namespace:=/car1` is a launch argument. Values are parsed as YAML, as
    `ros2 run ... -p` and `ros2 launch` do. Raises ValueError on bad syntax.
    """
    names = {s.name for s in specs}
    known = {s.name: set(_declared(s)) for s in specs}
    per_node: dict[str, dict] = {}
    launch_args: dict[str, str] = {}
    for item in items:
        key, sep, text = item.partition(":=")
        if not sep or not key or any(c.isspace() for c in key):
            raise ValueError(f"bad argument {item!r}: expected name:=value (e.g. agent.learn:=false)")
        try:
            value = yaml.safe_load(text) if text else ""
        except yaml.YAMLError as e:
            raise ValueError(f"bad value in {item!r}: {e}") from None
        if key in LAUNCH_ARGUMENTS:
            launch_args[key] = text
            continue
        node, dot, param = key.partition(".")
        if dot and node in names:
            if not param:
                raise ValueError(f"bad argument {item!r}: no parameter name after '{node}.'")
            per_node.setdefault(node, {})[param] = value
            continue
        targets = [n for n in names if key in known[n]]
        if not targets:
            raise ValueError(
                f"unknown parameter {key!r}: no node of this graph declares it in its config; "
                f"name the node to set it anyway (one of: {', '.join(sorted(names))}), e.g. agent.{key}:={text}"
            )
        for n in targets:
            per_node.setdefault(n, {})[key] = value
    return per_node, launch_args


# Launch arguments every graph (and every launch file) accepts.
LAUNCH_ARGUMENTS = {"namespace": "ROS namespace of every node, e.g. /car1 (default: none)",
                    "record": "true: a recorder node records every topic to MCAP (recorder.output:=FILE.mcap)"}


def _declared(spec: NodeSpec) -> dict:
    try:
        return node_parameters(spec)
    except FileNotFoundError:
        return dict(spec.parameters)
