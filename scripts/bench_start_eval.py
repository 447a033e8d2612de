"""Issue 23's start-up and evaluation targets, this tree beside a reference tree (today's code path before the
work: --reference) in one run, the arms interleaved and their order turning each round.

    .venv/bin/python scripts/bench_start_eval.py [--reference COMMIT] [--rounds 3] [--json FILE [--quick]]

Per round and arm, each in a fresh process of this .venv with the arm's tree first on PYTHONPATH
(bench_graph_train.measure):
  start       the sim graph (dqn) under the project's launcher: launch -> first cmd_vel (the agent's answer to
              the first state; scripts/bench_processes.py's one_run). Target <= 3 s.
  evaluate    `qpicar evaluate POLICY --profile car --seeds 100-109 --minutes 10` (2 workers, the default) for the
              reactive baseline, the committed cem policy (docs/results/best/policy.npz), a DQN checkpoint
              (made here, untrained: the cost of loading and driving a network) and a trained one (TRAINED_DQN,
              whose near ties this tree's greedy network hands to torch); wall time of the whole command,
              interpreter start included. Target <= 10 s. Each seed's crashes, duration and forward share must be
              the same on both arms.
The ratio reference/this in each round is the measure; the machine is shared, so absolute times swing with its
load (recorded at the end).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from bench_graph_train import START, geomean, interleaved, measure, unpack  # noqa: E402
from bench_record import write_record  # noqa: E402

from qpicar_ros.ros import ros_env  # noqa: E402

REFERENCE_COMMIT = "2270f2e"  # main before this work on issue 23's start-up and evaluation
ARMS = ("reference", "this")
TARGET_FIRST_COMMAND_S = 3.0
TARGET_EVALUATE_S = 10.0
SEEDS, MINUTES = "100-109", 10.0
TRAINED_DQN = ROOT / "docs/results/online/forward/runs/dqn_car_forward/seed0/checkpoint.pt"  # modern, car, 64-64
SAME = ("seed", "crashes", "duration_s", "forward_share", "crash_free_s")  # per seed, identical on both arms


def dqn_checkpoint(path: Path) -> Path:
    """An untrained DQN checkpoint (this tree's format, which both arms read)."""
    from qpicar_ros.learning.agent import AgentConfig, AgentCore

    AgentCore(AgentConfig(algorithm="dqn", learn=False)).save(path)
    return path


def evaluate(tree: Path, policy: str, out: Path, seeds: str, minutes: float) -> dict:
    """One `qpicar evaluate` on `tree`: its wall time and each seed's result."""
    t0 = time.monotonic()
    # -m qpicar_ros.cli: the command in either layout (qpicar_ros/cli.py in the reference, qpicar_ros/cli/ here)
    proc = subprocess.run([sys.executable, "-m", "qpicar_ros.cli", "evaluate", policy, "--profile", "car",
                           "--seeds", seeds, "--minutes", f"{minutes:g}", "--json", str(out)], cwd=tree,
                          env={**os.environ, "PYTHONPATH": str(tree)}, capture_output=True, text=True,
                          timeout=900)
    wall = time.monotonic() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"qpicar evaluate {policy} on {tree} failed:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    runs = json.loads(out.read_text())["runs"]
    return {"wall_s": wall, "runs": [{k: r[k] for k in SAME} for r in runs]}


def summarise(starts: list[dict], evals: dict[str, list[dict]], reference: str) -> dict:
    ref, new = ARMS
    first = {a: statistics.median(s[a]["first_command_s"] for s in starts) for a in ARMS}
    numbers = {"reference_commit": reference, "arms": list(ARMS), "seeds": SEEDS, "minutes": MINUTES,
               "starts": starts, "median_first_command_s": first,
               "start_speedup": geomean(s[ref]["first_command_s"] / s[new]["first_command_s"] for s in starts),
               "target_first_command_s": TARGET_FIRST_COMMAND_S,
               "first_command_target_met_in_run": first[new] <= TARGET_FIRST_COMMAND_S,
               "target_evaluate_s": TARGET_EVALUATE_S, "evaluate": {}}
    for policy, rounds in evals.items():
        med = {a: statistics.median(r[a]["wall_s"] for r in rounds) for a in ARMS}
        numbers["evaluate"][policy] = {
            "rounds": rounds, "median_wall_s": med,
            "speedup": geomean(r[ref]["wall_s"] / r[new]["wall_s"] for r in rounds),
            "identical_results": all(r[ref]["runs"] == r[new]["runs"] for r in rounds),
            "target_met_in_run": med[new] <= TARGET_EVALUATE_S}
    return numbers


def verdict(numbers: dict) -> str:
    ref, new = ARMS
    first = numbers["median_first_command_s"]
    lines = [f"first command, median: {ref} {first[ref]:.2f} s, {new} {first[new]:.2f} s "
             f"({numbers['start_speedup']:.2f}x); target <= {TARGET_FIRST_COMMAND_S:g} s: "
             f"{'met' if numbers['first_command_target_met_in_run'] else 'not met'} in this run"]
    for policy, e in numbers["evaluate"].items():
        med = e["median_wall_s"]
        lines.append(f"evaluate {policy}, median wall: {ref} {med[ref]:.1f} s, {new} {med[new]:.1f} s "
                     f"({e['speedup']:.2f}x), identical results: {'yes' if e['identical_results'] else 'NO'}; "
                     f"target <= {TARGET_EVALUATE_S:g} s: {'met' if e['target_met_in_run'] else 'not met'}")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", default=REFERENCE_COMMIT, help="the reference arm's commit")
    parser.add_argument("--rounds", type=int, default=3, help="rounds (each arm once per round, per measurement)")
    parser.add_argument("--json", type=Path, help="also write the numbers, command, date, machine and commit here")
    parser.add_argument("--quick", action="store_true", help="one seed, one simulated minute; --json: marked quick")
    args = parser.parse_args()
    global SEEDS, MINUTES
    if args.quick:
        SEEDS, MINUTES = "100-101", 1.0
    ros_env.localhost_only()  # inherited by every measurement, each of which claims a ROS domain of its own
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="qpicar_bench_start_eval_") as tmp:
        tmp = Path(tmp)
        trees = {"reference": unpack(args.reference, tmp), "this": ROOT}
        policies = {"reactive": "reactive", "cem": str(ROOT / "docs/results/best/policy.npz"),
                    "dqn": str(dqn_checkpoint(tmp / "dqn.ckpt")), "dqn_trained": str(TRAINED_DQN)}

        def start_one(k: int, arm: str) -> dict:
            r = measure(START, trees[arm], {}, str(ROOT))  # every arm measured by this tree's one_run
            print(f"start {k + 1} {arm}: first command {r['first_command_s']:.2f} s after launch", flush=True)
            return r

        def evaluate_one(policy: str):
            def one(k: int, arm: str) -> dict:
                r = evaluate(trees[arm], policies[policy], tmp / f"{policy}_{arm}.json", SEEDS, MINUTES)
                print(f"evaluate {policy} {k + 1} {arm}: {r['wall_s']:.1f} s", flush=True)
                return r
            return one

        starts = interleaved(args.rounds, start_one, ARMS)
        evals = {policy: interleaved(args.rounds, evaluate_one(policy), ARMS) for policy in policies}
    numbers = summarise(starts, evals, args.reference)
    numbers["bench_wall_s"] = time.monotonic() - started
    print(verdict(numbers))
    write_record(args.json, "start_eval", numbers, args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
