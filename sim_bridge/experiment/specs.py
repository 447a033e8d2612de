"""The experiment's rows: what a run is (RunSpec), the report's rows, and the parameters each node gets.

A row is an algorithm's agent parameters, a training length in simulated minutes and a seed; every
path (sim_bridge/experiment/ros_runs.py, headless_runs.py) runs it from the same node overrides.
"""
import shutil
from dataclasses import dataclass
from pathlib import Path

# ros: every node its own process (qpicar_ros.ros.launcher); ros-single: the same nodes in one executor of this
# process (real DDS, deterministic callback order); headless: the core classes without ROS.
PATHS = ("ros", "ros-single", "headless")

# The sim advances on its own only after this long without a command. Every such advance while a command
# is still on its way starts a second command chain that never ends (msg_notes/experiment.md), so the
# experiment keeps it far above any stall of a loaded machine; it also paces the graph's first tick.
LOCKSTEP_TIMEOUT = 0.5  # wall s


@dataclass(frozen=True)
class RunSpec:
    name: str  # folder name and key, e.g. "dqn_relu"
    label: str  # column title, e.g. "DQN (ReLU)"
    minutes: float  # simulated minutes to run
    agent: dict  # agent parameters that make this row; everything else is config/agent.yaml's default
    seed: int  # sim seed; recovery gets seed + 1, agent seed + 2
    learn: bool = True
    checkpoint_in: str | None = None  # policy to load (greedy evaluation)

    @property
    def seeds(self) -> dict[str, int]:
        return {"sim": self.seed, "recovery": self.seed + 1, "agent": self.seed + 2}


def report_specs(minutes_q: float = 120.0, minutes_dqn: float = 75.0, seed: int = 0,
                 modern: bool = True, only: tuple[str, ...] | None = None) -> list[RunSpec]:
    """The report's three rows (its hyperparameters are config/agent.yaml's defaults), plus DQN modern."""
    # The report's rows keep the original code's reward, so Table 1 compares like with like; DQN modern (not in
    # the report) learns the default reward (report_text: spinning in place is not optimal, msg_notes/agent.md).
    specs = [
        RunSpec("qtable", "Q-table", minutes_q, {"algorithm": "qlearning", "reward": "original"}, seed),
        RunSpec("dqn_relu", "DQN (ReLU)", minutes_dqn,
                {"algorithm": "dqn", "dqn_mode": "thesis", "activation": "relu", "reward": "original"}, seed + 100),
        RunSpec("dqn_softplus", "DQN (Softplus)", minutes_dqn,
                {"algorithm": "dqn", "dqn_mode": "thesis", "activation": "softplus", "reward": "original"},
                seed + 200),
    ]
    if modern:
        specs.append(RunSpec("dqn_modern", "DQN modern (ReLU)", minutes_dqn,
                             {"algorithm": "dqn", "dqn_mode": "modern", "activation": "relu"}, seed + 300))
    if only:
        unknown = set(only) - {s.name for s in specs}
        if unknown:
            raise ValueError(f"unknown rows {sorted(unknown)}; known: {[s.name for s in specs]}")
        specs = [s for s in specs if s.name in only]
    return specs


BASELINE_LABELS = {"random": "random (baseline)", "full_left": "constant full left (baseline, sensorless)",
                   "reactive": "reactive controller (baseline)"}


def baseline_specs(seed: int = 0) -> list[RunSpec]:
    """The fixed policies evaluated beside the learners (qpicar_ros.learning.baselines), driven by the agent
    (`policy` parameter) through the same path; nothing to train (minutes 0). Evaluation seeds are the learners'."""
    return [RunSpec(name, label, 0.0, {"algorithm": "qlearning", "policy": name}, seed + 400 + 100 * i, learn=False)
            for i, (name, label) in enumerate(BASELINE_LABELS.items())]


def checkpoint_name(spec: RunSpec) -> str:
    return "checkpoint.pt" if spec.agent.get("algorithm") == "dqn" else "checkpoint.npz"


def node_overrides(spec: RunSpec, run_dir: Path, extra: dict[str, dict] | None = None) -> dict[str, dict]:
    """Parameters of each node of the run, beyond their config/<node>.yaml defaults: the one description
    both paths use (the ROS path hands it to the launcher, the headless path to its core classes).

    `extra` ({node: {parameter: value}}, e.g. a simulator profile from a sweep) goes under the row's own
    parameters: seeds, files and learn always come from `spec`."""
    checkpoint = run_dir / checkpoint_name(spec)
    if spec.checkpoint_in is not None and Path(spec.checkpoint_in) != checkpoint:
        # The agent loads and may autosave its checkpoint: work on a copy, never on the trained file.
        shutil.copyfile(spec.checkpoint_in, checkpoint)
    own = {
        "sim": {"mode": "lockstep", "seed": spec.seeds["sim"], "lockstep_timeout": LOCKSTEP_TIMEOUT},
        "recovery": {"seed": spec.seeds["recovery"], "crash_log": str(run_dir / "crash_log.csv")},
        "agent": {**spec.agent, "seed": spec.seeds["agent"], "learn": spec.learn, "checkpoint": str(checkpoint)},
    }
    extra = extra or {}
    return {node: {**extra.get(node, {}), **own.get(node, {})} for node in {**extra, **own}}
