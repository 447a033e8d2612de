"""Training through the full ROS graph (issue 23): a DQN (ReLU) row of `qpicar experiment`, every node its own
process, today's code beside a reference in one run; and the sim graph's start-up to its first command.

    .venv/bin/python scripts/bench_graph_train.py [--reference COMMIT] [--minutes 75] [--rounds 2] [--starts 2]
        [--json FILE [--quick]]

Arms, each measured in a fresh process of this .venv (so every arm pays the same imports outside its figure):
  reference  the tree of --reference (default: the commit before issue 23's work), unpacked with `git archive`
             into a temporary folder and put first on PYTHONPATH, so the graph's processes run its code;
  single     this tree with `executor:=single` on all four nodes (the SingleThreadedExecutor every node spun on
             before the parameter): what the executor alone is worth, beside the rest;
  events     this tree on its defaults (`executor: events`).
Each round trains the row once per arm (sim_bridge.experiment.run.train, path `ros`, the same seeds), the arms'
order turning each round, so the machine's load hits all alike: each round's wall-time ratio reference/events is
the measure, its absolute figures beside it. Then `--starts` start-ups per arm, interleaved the same way: launch
-> first cmd_vel (scripts/bench_processes.py's one_run). Issue 23's targets: 75 simulated minutes in <= 45 s of
run wall (>= 100x real time), first command <= 3 s after launch. The issue measured the reference path on this
machine at 94 s and 4.35 s, so each target is decided as a ratio to the reference arm in the same run, which
the machine's load slows alike: a speed-up of at least 94 / 45 = 2.09 and a start-up at least 4.35 / 3 = 1.45
times as quick. The absolute figures are printed beside them (met or not on this run's machine load).
"""
import argparse
import io
import json
import math
import os
import re
import statistics
import subprocess
import sys
import sysconfig
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_record import write_record  # noqa: E402

from qpicar_ros.ros import ros_env  # noqa: E402

REFERENCE_COMMIT = "c29c4e1"  # main before issue 23
ARMS = ("reference", "single", "events")  # the reference first
GRAPH_NODES = ("sim", "discretiser", "recovery", "agent")
TARGET_SPEEDUP = 100.0  # simulated s per wall s: 75 simulated min in <= 45 s
TARGET_FIRST_COMMAND_S = 3.0
# Issue 23's own measurements of the reference path on this machine; the targets as ratios to it (module doc)
ISSUE_REFERENCE = {"wall_s": 94.0, "first_command_s": 4.35}
TARGET_RATIO = {"train": ISSUE_REFERENCE["wall_s"] / 45.0, "start": ISSUE_REFERENCE["first_command_s"] / 3.0}

# One measurement in a process of its own, on the tree first on PYTHONPATH; prints one JSON line.
TRAIN = """
import json, sys, tempfile
from pathlib import Path
from sim_bridge.experiment.run import train
from sim_bridge.experiment.specs import report_specs
(spec,) = report_specs(minutes_dqn=float(sys.argv[1]), only=("dqn_relu",))
with tempfile.TemporaryDirectory(prefix="qpicar_bench_train_") as run_dir:
    o = train(spec, Path(run_dir), "ros", extra_overrides=json.loads(sys.argv[2]) or None)
print(json.dumps({"wall_s": o.wall_time, "sim_s": o.sim_time, "speedup": o.speedup, "crashes": o.summary.crashes,
                  "mean_duration_s": o.summary.mean_duration, "lockstep": o.lockstep}))
"""
START = """
import json, os, sys
sys.path.insert(0, os.path.join(sys.argv[1], "scripts"))
from bench_processes import one_run
from qpicar_ros.ros import ros_env
ros_env.localhost_only()
os.environ["ROS_DOMAIN_ID"] = str(ros_env.claim_domain_id())
extra = json.loads(sys.argv[2])
r = one_run("dqn", 1.0, extra) if extra else one_run("dqn", 1.0)
print(json.dumps({"first_command_s": r["first_command"], "first_stamp_s": r["first_stamp"],
                  "checkpoint_saved": r["saved"]}))
"""


def on(executor: str) -> dict[str, dict]:
    """The node overrides that put every node of the graph on `executor`."""
    return {node: {"executor": executor} for node in GRAPH_NODES}


def unpack(commit: str, into: Path) -> Path:
    """The tree of `commit` (git archive) under `into`, with a Python of its own (reference_python)."""
    archive = subprocess.run(["git", "archive", "--format=tar", commit], cwd=ROOT, capture_output=True, check=True)
    tree = into / commit
    tree.mkdir()
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(tree, filter="data")
    reference_python(tree, archive_file(commit, "setup.py"))
    return tree


def archive_file(commit: str, path: str) -> str:
    return subprocess.run(["git", "show", f"{commit}:{path}"], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout


def reference_python(tree: Path, setup_py: str) -> Path:
    """A venv for `tree` (tree/.venv_ref) that sees this .venv's packages, but installs the tree's own console
    scripts as the package's entry points: the launcher finds a node's entry point in the installed metadata,
    and this .venv's name this tree's modules (qpicar_ros.cli.entry_points), which an older tree lacks. No
    scripts in its bin, so the launcher runs `python -c "from <module> import <function> ..."` for each node."""
    venv = tree / ".venv_ref"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    (site,) = venv.glob("lib/python*/site-packages")
    (site / "this_venv.pth").write_text(f"import site; site.addsitedir({sysconfig.get_path('purelib')!r})\n")
    block = setup_py[setup_py.index('"console_scripts"'):]
    scripts = re.findall(r'"(\w+) = ([\w.]+:\w+)"', block[:block.index("]")])
    dist = site / "qpicar_ros-0.0.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: qpicar_ros\nVersion: 0.0.0\n")
    (dist / "entry_points.txt").write_text("[console_scripts]\n" + "".join(f"{n} = {e}\n" for n, e in scripts))
    return venv / "bin" / "python"


def measure(code: str, tree: Path, extra: dict, *args: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    python = tree / ".venv_ref" / "bin" / "python"
    proc = subprocess.run([str(python) if python.exists() else sys.executable, "-c", code, *args,
                           json.dumps(extra)], cwd=tree, env=env, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"a measurement on {tree} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def interleaved(rounds: int, one, arms: tuple[str, ...] = ARMS) -> list[dict]:
    """`rounds` rounds of one(round, arm) for every arm, the order turning each round."""
    results = []
    for k in range(rounds):
        order = arms[k % len(arms):] + arms[:k % len(arms)]
        results.append({arm: one(k, arm) for arm in order})
    return results


def geomean(values) -> float:
    values = list(values)
    return math.exp(sum(math.log(v) for v in values) / len(values))


def summarise(train: list[dict], starts: list[dict], minutes: float, reference: str) -> dict:
    ref, new = ARMS[0], ARMS[-1]
    numbers = {"minutes": minutes, "reference_commit": reference, "arms": list(ARMS), "rounds": train,
               "speedup_over_reference": {a: geomean(r[ref]["wall_s"] / r[a]["wall_s"] for r in train) for a in ARMS},
               "median_wall_s": {a: statistics.median(r[a]["wall_s"] for r in train) for a in ARMS},
               "target_speedup": TARGET_SPEEDUP, "issue_reference": ISSUE_REFERENCE, "target_ratio": TARGET_RATIO,
               "absolute_target_met_in_run": statistics.median(r[new]["speedup"] for r in train) >= TARGET_SPEEDUP}
    numbers["target_met_in_run"] = numbers["speedup_over_reference"][new] >= TARGET_RATIO["train"]
    if starts:
        first = {a: statistics.median(s[a]["first_command_s"] for s in starts) for a in ARMS}
        quicker = {a: geomean(s[ref]["first_command_s"] / s[a]["first_command_s"] for s in starts) for a in ARMS}
        numbers.update({"starts": starts, "median_first_command_s": first, "start_speedup_over_reference": quicker,
                        "target_first_command_s": TARGET_FIRST_COMMAND_S,
                        "first_command_target_met_in_run": quicker[new] >= TARGET_RATIO["start"],
                        "absolute_first_command_target_met_in_run": first[new] <= TARGET_FIRST_COMMAND_S})
    return numbers


def verdict(numbers: dict) -> str:
    new = ARMS[-1]
    med, up = numbers["median_wall_s"], numbers["speedup_over_reference"]
    lines = ["training, median wall: " + ", ".join(f"{a} {med[a]:.1f} s" for a in ARMS),
             "speed-up over the reference (geometric mean of the rounds): " + ", ".join(
                 f"{a} {up[a]:.2f}x" for a in ARMS[1:]),
             f"target: {new} >= {TARGET_RATIO['train']:.2f}x the reference's speed: "
             f"{_met(numbers['target_met_in_run'])}; absolute, >= {TARGET_SPEEDUP:.0f}x real time (median of the "
             f"rounds, at this run's load): {_met(numbers['absolute_target_met_in_run'])}"]
    if "median_first_command_s" in numbers:
        first, quicker = numbers["median_first_command_s"], numbers["start_speedup_over_reference"]
        lines.append("first command, median: " + ", ".join(f"{a} {first[a]:.2f} s" for a in ARMS) +
                     f"; {new} {quicker[new]:.2f}x as quick as the reference (geometric mean); target >= "
                     f"{TARGET_RATIO['start']:.2f}x: {_met(numbers['first_command_target_met_in_run'])}; absolute, "
                     f"<= {TARGET_FIRST_COMMAND_S:g} s: {_met(numbers['absolute_first_command_target_met_in_run'])}")
    return "\n".join(lines)


def _met(met: bool) -> str:
    return "met in this run" if met else "not met in this run"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", default=REFERENCE_COMMIT, help="the reference arm's commit")
    parser.add_argument("--minutes", type=float, default=75.0, help="simulated minutes per training run")
    parser.add_argument("--rounds", type=int, default=2, help="training rounds (each arm once per round)")
    parser.add_argument("--starts", type=int, default=2, help="start-up rounds (each arm once per round; 0: none)")
    parser.add_argument("--json", type=Path, help="also write the numbers, command, date, machine and commit here")
    parser.add_argument("--quick", action="store_true", help="--json: mark the record as a shortened run")
    args = parser.parse_args()
    ros_env.localhost_only()  # inherited by every measurement, each of which claims a ROS domain of its own
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="qpicar_bench_ref_") as tmp:
        trees = {"reference": unpack(args.reference, Path(tmp)), "single": ROOT, "events": ROOT}
        extras = {"reference": {}, "single": on("single"), "events": {}}

        def train_one(k: int, arm: str) -> dict:
            r = measure(TRAIN, trees[arm], extras[arm], str(args.minutes))
            print(f"round {k + 1} {arm}: {r['sim_s'] / 60:.1f} simulated min in {r['wall_s']:.1f} s "
                  f"({r['speedup']:.1f}x real time), {r['crashes']} crashes, mean {r['mean_duration_s']:.2f} s",
                  flush=True)
            return r

        def start_one(k: int, arm: str) -> dict:
            r = measure(START, trees[arm], extras[arm], str(ROOT))  # every arm measured by this tree's one_run
            print(f"start {k + 1} {arm}: first command {r['first_command_s']:.2f} s after launch", flush=True)
            return r

        train = interleaved(args.rounds, train_one)
        starts = interleaved(args.starts, start_one)
    numbers = summarise(train, starts, args.minutes, args.reference)
    numbers["bench_wall_s"] = time.monotonic() - started
    print(verdict(numbers))
    write_record(args.json, "graph_train", numbers, args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
