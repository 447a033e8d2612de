"""What a sweep runs: configurations (an experiment row + node parameters) x seeds, from the CLI or YAML.

A configuration is one of the experiment's rows (sim_bridge.experiment.report_specs: its algorithm,
its seeds' offsets) with a training length and node parameters on top, e.g. a simulator profile
(`sim.sonar_noise_std: 0.02`), a reward scale or a hyper-parameter (`agent.dqn_gamma: 0.5`). A grid
multiplies rows by the values of each varied parameter. YAML:

    seeds: 10                 # or a list [0, 1, 2] or "0-9"
    path: headless            # or ros (the ROS graph, every node its own process)
    curve_every_min: 5        # greedy evaluation every K simulated minutes (0: none)
    eval_minutes: 10
    eval_runs: 1
    configurations:           # explicit ones ...
      - {row: qtable, minutes: 120}
      - {row: dqn_relu, name: relu_noisy, minutes: 75, set: {sim: {sonar_noise_std: 0.02}}}
    grid:                     # ... and/or a product
      rows: [dqn_relu, dqn_softplus]
      minutes: 75
      set: {agent: {reward_scale: 0.01}}
      vary: {agent.dqn_gamma: [0.3, 0.9]}
"""
import itertools
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace

from sim_bridge.experiment import RunSpec, report_specs
from sim_bridge.reports.results_report import REPORT_TABLE1

PATHS = ("headless", "ros")
# The run's identity: a sweep sets these itself, per seed and run folder.
RESERVED = {"sim": {"seed", "mode"}, "recovery": {"seed", "crash_log"},
            "agent": {"seed", "learn", "checkpoint", "overwrite"}}
NODES = ("sim", "discretiser", "recovery", "agent")
# The report's training lengths (Table 1), the default for a row not given minutes.
ROW_MINUTES = {name: float(col.minutes) for name, col in REPORT_TABLE1.items()} | {"dqn_modern": 75.0}


class SweepError(ValueError):
    """A sweep description that cannot run (the message says what and where)."""


@dataclass(frozen=True)
class Configuration:
    name: str  # unique in the sweep; the results folder and the table row
    row: str  # an experiment row: qtable, dqn_relu, dqn_softplus, dqn_modern
    minutes: float  # simulated training minutes
    overrides: dict = field(default_factory=dict)  # {node: {parameter: value}} on top of the row's

    def spec(self, seed: int) -> RunSpec:
        """The experiment's RunSpec of this configuration for sweep seed `seed` (seed 0: the experiment's row)."""
        (base,) = report_specs(seed=seed, only=(self.row,))
        agent = {**base.agent, **self.overrides.get("agent", {})}
        label = base.label if self.name == self.row else f"{base.label}: {self.name}"
        return replace(base, name=self.name, label=label, minutes=self.minutes, agent=agent)

    def node_extra(self) -> dict:
        """The non-agent overrides (the agent's are in the RunSpec)."""
        return {node: dict(values) for node, values in self.overrides.items() if node != "agent"}


@dataclass(frozen=True)
class SweepSpec:
    configurations: tuple[Configuration, ...]
    seeds: tuple[int, ...]
    path: str = "headless"
    curve_every_min: float = 5.0  # 0: no learning curve (only the final greedy evaluation)
    eval_minutes: float = 10.0  # one greedy evaluation drive; also the competence criterion
    eval_runs: int = 1  # greedy drives per curve point, on seeds eval_seed + 10 i
    eval_seed: int = 1000

    def __post_init__(self):
        names = [c.name for c in self.configurations]
        if not names:
            raise SweepError("a sweep needs at least one configuration")
        if len(set(names)) != len(names):
            raise SweepError(f"configuration names must be unique: {names}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise SweepError(f"seeds must be distinct and at least one: {list(self.seeds)}")
        if self.path not in PATHS:
            raise SweepError(f"path must be one of {PATHS}, got {self.path!r}")
        if self.curve_every_min < 0 or not self.eval_minutes > 0 or self.eval_runs < 1:
            raise SweepError("curve_every_min >= 0, eval_minutes > 0 and eval_runs >= 1 are required")

    def runs(self) -> list[tuple[Configuration, int]]:
        """Every (configuration, seed), seed by seed: an interrupted sweep has every configuration's first seeds."""
        return [(c, s) for s in self.seeds for c in self.configurations]

    def as_dict(self) -> dict:
        return {**asdict(self), "configurations": [asdict(c) for c in self.configurations], "seeds": list(self.seeds)}

    @classmethod
    def from_dict(cls, data: Mapping) -> "SweepSpec":
        configs = tuple(Configuration(**c) for c in data["configurations"])
        return cls(**{**data, "configurations": configs, "seeds": tuple(data["seeds"])})


def parse_seeds(value) -> tuple[int, ...]:
    """10 -> 0..9; "3-5" -> 3, 4, 5; "0,2,7" or [0, 2, 7] -> those."""
    if isinstance(value, bool):
        raise SweepError(f"seeds: expected a count, a range or a list, got {value!r}")
    if isinstance(value, int):
        if value < 1:
            raise SweepError(f"seeds: a count must be >= 1, got {value}")
        return tuple(range(value))
    if isinstance(value, str):
        m = re.fullmatch(r"\s*(\d+)\s*-\s*(\d+)\s*", value)
        if m:
            lo, hi = int(m[1]), int(m[2])
            if hi < lo:
                raise SweepError(f"seeds: empty range {value!r}")
            return tuple(range(lo, hi + 1))
        if value.strip().isdigit():
            return parse_seeds(int(value))
        value = value.split(",")
    try:
        return tuple(int(v) for v in value)
    except (TypeError, ValueError):
        raise SweepError(f"seeds: expected a count, a range like 0-9 or a list of integers, got {value!r}") from None


def parse_assignment(text: str) -> tuple[str, str, object]:
    """'agent.dqn_gamma=0.5' -> ('agent', 'dqn_gamma', 0.5): the value as YAML reads it."""
    import yaml

    key, sep, raw = text.partition("=")
    node, dot, param = key.strip().partition(".")
    if not sep or not dot or not param:
        raise SweepError(f"expected NODE.PARAMETER=VALUE, got {text!r}")
    return node, param, yaml.safe_load(raw)


def _check_overrides(overrides: Mapping, where: str) -> dict:
    if not isinstance(overrides, Mapping):
        raise SweepError(f"{where}: expected {{node: {{parameter: value}}}}, got {overrides!r}")
    out = {}
    for node, values in overrides.items():
        if node not in NODES:
            raise SweepError(f"{where}: unknown node {node!r}; nodes: {', '.join(NODES)}")
        if not isinstance(values, Mapping):
            raise SweepError(f"{where}: {node}: expected {{parameter: value}}, got {values!r}")
        reserved = sorted(set(values) & RESERVED.get(node, set()))
        if reserved:
            raise SweepError(f"{where}: {node}.{', '.join(reserved)} is set by the sweep itself (seeds, files)")
        out[node] = dict(values)
    return out


def _merge(*layers: Mapping) -> dict:
    out: dict = {}
    for layer in layers:
        for node, values in layer.items():
            out.setdefault(node, {}).update(values)
    return out


def _row_names() -> list[str]:
    return [s.name for s in report_specs()]


def _configuration(row: str, minutes, overrides: dict, name: str | None, where: str) -> Configuration:
    if row not in _row_names():
        raise SweepError(f"{where}: unknown row {row!r}; rows: {', '.join(_row_names())}")
    minutes = ROW_MINUTES[row] if minutes is None else minutes
    if isinstance(minutes, Mapping):  # per row, e.g. {qtable: 120, dqn_relu: 75}
        minutes = minutes.get(row, ROW_MINUTES[row])
    try:
        minutes = float(minutes)
    except (TypeError, ValueError):
        raise SweepError(f"{where}: minutes must be a number, got {minutes!r}") from None
    if not minutes > 0:
        raise SweepError(f"{where}: minutes must be positive, got {minutes}")
    return Configuration(name or row, row, minutes, overrides)


def grid_configurations(rows: Sequence[str], minutes=None, overrides: Mapping | None = None,
                        vary: Mapping[str, Sequence] | None = None, where: str = "grid") -> list[Configuration]:
    """rows x every combination of the varied parameters ('node.param': [values]); names say the values."""
    base = _check_overrides(overrides or {}, where)
    axes = []
    for key, values in (vary or {}).items():
        node, param, _ = parse_assignment(f"{key}=0")
        _check_overrides({node: {param: None}}, where)
        if isinstance(values, str | bytes) or not isinstance(values, Sequence) or not values:
            raise SweepError(f"{where}: vary {key}: expected a non-empty list of values, got {values!r}")
        axes.append([(node, param, v) for v in values])
    out = []
    for row in rows:
        for combo in itertools.product(*axes):
            layer: dict = {}
            for node, param, value in combo:
                layer.setdefault(node, {})[param] = value
            name = row + "".join(f"_{param}={value}" for _, param, value in combo)
            out.append(_configuration(row, minutes, _merge(base, layer), name, where))
    return out


def spec_from_yaml(text: str, where: str = "sweep file") -> SweepSpec:
    import yaml

    data = yaml.safe_load(text) or {}
    if not isinstance(data, Mapping):
        raise SweepError(f"{where}: expected a mapping at the top")
    known = {"seeds", "path", "curve_every_min", "eval_minutes", "eval_runs", "eval_seed", "configurations", "grid"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise SweepError(f"{where}: unknown keys {unknown}; known: {sorted(known)}")
    configs = []
    for i, c in enumerate(data.get("configurations") or []):
        here = f"{where}: configurations[{i}]"
        if not isinstance(c, Mapping) or "row" not in c or set(c) - {"row", "name", "minutes", "set"}:
            raise SweepError(f"{here}: expected {{row, name?, minutes?, set?}}, got {c!r}")
        configs.append(_configuration(c["row"], c.get("minutes"), _check_overrides(c.get("set") or {}, here),
                                      c.get("name"), here))
    grid = data.get("grid")
    if grid is not None:
        if not isinstance(grid, Mapping) or "rows" not in grid or set(grid) - {"rows", "minutes", "set", "vary"}:
            raise SweepError(f"{where}: grid: expected {{rows, minutes?, set?, vary?}}, got {grid!r}")
        configs += grid_configurations(grid["rows"], grid.get("minutes"), grid.get("set"), grid.get("vary"),
                                       f"{where}: grid")
    options = {k: data[k] for k in ("path", "curve_every_min", "eval_minutes", "eval_runs", "eval_seed") if k in data}
    return SweepSpec(tuple(configs), parse_seeds(data.get("seeds", 10)), **options)
