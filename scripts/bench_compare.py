#!/usr/bin/env python3
"""Two source trees side by side on one machine at the same time: bench_sim.py and bench_agent.py of each.

    bash scripts/bench_compare.sh OLD_TREE NEW_TREE [--seconds 5] [--states 3000] [--rounds 2] [--no-agent]
        [--json FILE]

Each tree runs its own scripts/bench_*.py with its own .venv/bin/python, both at once, each pinned to one CPU
(bench_sim.py --cpu, taskset for bench_agent.py), so the machine's load hits both alike. Round k swaps the CPUs
(old on 0 and new on 1, then old on 1 and new on 0) so neither tree keeps the busier core. The printed output
of each script is parsed (an old tree's scripts have no --json); only figures both trees print are compared.
An old tree's bench_sim.py has one headless line (its World had no fidelity profiles): it is compared with the
new tree's ideal profile. The closed loops run each tree's sim node on its own defaults.
Printed: each round's figures of both trees and new/old, then the geometric mean of new/old over the rounds.
"""
import argparse
import math
import os
import re
import subprocess
import sys
from pathlib import Path

from bench_record import write_record

RATE = re.compile(r"^(headless World steps/s|lockstep closed loop)(.*): ([\d,]+)(?: ticks/s)?(?: \(.*\))?$")
PROFILE = re.compile(r", (\w+) profile")
ALGORITHM = re.compile(r"^([\w-]+):$")
LATENCY = re.compile(r"^  (core act|core learn step|node state->Twist|ros round trip)\s+median ([\d.]+) ms, "
                     r"p99 ([\d.]+) ms")


def parse_sim(text: str) -> dict[str, float]:
    """{figure: rate} from bench_sim.py's output; an old tree's one headless line is its World with no profile."""
    figures = {}
    for line in text.splitlines():
        match = RATE.match(line)
        if not match:
            continue
        what, detail, rate = match.groups()
        if what.startswith("headless"):
            profile = PROFILE.search(detail)
            key = f"headless steps/s, {profile.group(1) if profile else 'ideal'}"
        else:
            key = "closed loop ticks/s" + detail.split("(")[0].rstrip()
        figures[key] = float(rate.replace(",", ""))
    return figures


def parse_agent(text: str) -> dict[str, float]:
    """{figure: median ms} from bench_agent.py's output."""
    figures, algorithm = {}, None
    for line in text.splitlines():
        if match := ALGORITHM.match(line):
            algorithm = match.group(1)
        elif (match := LATENCY.match(line)) and algorithm:
            figures[f"{algorithm} {match.group(1)} median ms"] = float(match.group(2))
    return figures


def number(value: float) -> str:
    return f"{value:,.0f}" if value >= 100 else f"{value:.3f}"


def start(tree: Path, cpu: int, script: list[str]) -> subprocess.Popen:
    python = tree / ".venv" / "bin" / "python"
    if not python.is_file():
        sys.exit(f"bench_compare: {python} is missing (run bash scripts/test.sh once in {tree})")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen(["taskset", "-c", str(cpu), str(python), "-u", *script], cwd=tree, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def side_by_side(trees: dict[str, Path], cpus: dict[str, int], script: list[str], parse) -> dict[str, dict]:
    """Run `script` in both trees at once (each on its CPU); {tree label: parsed figures}."""
    running = {label: start(tree, cpus[label], [a.replace("{cpu}", str(cpus[label])) for a in script])
               for label, tree in trees.items()}
    figures = {}
    for label, process in running.items():
        out, err = process.communicate()
        if process.returncode:
            sys.exit(f"bench_compare: {trees[label]}: {' '.join(script)} failed ({process.returncode}):\n{err}")
        figures[label] = parse(out)
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--seconds", type=float, default=5.0, help="bench_sim.py --seconds (5)")
    parser.add_argument("--states", type=int, default=3000, help="bench_agent.py --states (3000)")
    parser.add_argument("--rounds", type=int, default=2, help="rounds, the CPUs swapped every round (2)")
    parser.add_argument("--no-agent", action="store_true", help="only bench_sim.py")
    parser.add_argument("--json", type=Path, help="also write every round's figures and the means here")
    args = parser.parse_args()
    trees = {"old": args.old.resolve(), "new": args.new.resolve()}
    commits = {}
    for label, tree in trees.items():
        commits[label] = subprocess.run(["git", "log", "-1", "--format=%h %s"], cwd=tree, capture_output=True,
                                        text=True).stdout.strip()
        print(f"{label}: {tree} ({commits[label] or 'not a git checkout'})")
    benches = [(["scripts/bench_sim.py", "--seconds", f"{args.seconds:g}", "--cpu", "{cpu}"], parse_sim)]
    if not args.no_agent:
        benches.append((["scripts/bench_agent.py", "--states", str(args.states)], parse_agent))
    ratios: dict[str, list[float]] = {}
    rounds = []
    for k in range(args.rounds):
        cpus = {"old": k % 2, "new": 1 - k % 2}
        print(f"\nround {k + 1}: old on CPU {cpus['old']}, new on CPU {cpus['new']}, at the same time")
        for script, parse in benches:
            figures = side_by_side(trees, cpus, script, parse)
            rounds.append({"round": k + 1, "cpus": cpus, "script": script[0], "figures": figures})
            print(f"| {script[0]} | old | new | new/old |\n|---|---|---|---|")
            for key in [f for f in figures["new"] if f in figures["old"]]:
                old, new = figures["old"][key], figures["new"][key]
                ratio = new / old if old else math.nan
                ratios.setdefault(key, []).append(ratio)
                print(f"| {key} | {number(old)} | {number(new)} | {ratio:.2f} |", flush=True)
            only = sorted(set(figures["new"]) ^ set(figures["old"]))
            if only:
                print(f"(in one tree only, not compared: {', '.join(only)})")
    print(f"\ngeometric mean of new/old over {args.rounds} rounds (rates: > 1 is faster; ms: < 1 is faster):")
    means = {}
    for key, values in ratios.items():
        valid = [v for v in values if v > 0 and math.isfinite(v)]
        means[key] = math.exp(sum(map(math.log, valid)) / len(valid)) if valid else math.nan
        print(f"  {key}: {means[key]:.2f}  (rounds: {', '.join(f'{v:.2f}' for v in values)})")
    write_record(args.json, "compare", {"trees": {k: str(v) for k, v in trees.items()}, "tree_commits": commits,
                                        "seconds": args.seconds, "states": args.states, "rounds": rounds,
                                        "new_over_old_geometric_mean": means},
                 program=("bash", "scripts/bench_compare.sh"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
