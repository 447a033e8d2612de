"""Why the report's learners lose to the reactive controller: each policy's discounted return under each learner's
own objective, beside its crash-free driving (issue: "Diagnosis first"; docs/results/diagnosis/returns.md).

    python -m sim_bridge.diagnosis --out docs/results/diagnosis/returns --workers 2

For every learner of the committed sweep (docs/results/sweep/runs/<row>/seed<i>/checkpoint.*) and every baseline,
greedy drives on the car profile (sim_bridge.evaluation.drive: learn=false), scored under every learner's
(reward, discount). A baseline whose return under a learner's objective is higher than that learner's own greedy
policy's means the optimisation failed (a better policy by its own measure was there); a lower one means the
objective does not ask for what we want (the learner found what it was asked for).
"""
import argparse
import json
from pathlib import Path

from qpicar_ros.core.atomic_io import atomic_write_bytes
from sim_bridge import evaluation
from sim_bridge.reports import stats

SWEEP_RUNS = Path("docs/results/sweep/runs")
# Each learner's objective (sim_bridge/experiment/specs.py's rows; config/agent.yaml's discounts) and the car
# learner's: the task reward, judged per step (cem has no discount; 0.97 is a horizon of about 8 s at 4 Hz).
OBJECTIVES = {"qtable": ("original", 0.1), "dqn_relu": ("original", 0.3), "dqn_softplus": ("original", 0.3),
              "dqn_modern": ("report_text", 0.3), "cem": ("task", 0.97)}
BASELINES = ("reactive", "full_left", "random")


def policies(runs_dir: Path, best: Path | None) -> dict[str, list[str]]:
    """{name: the policies driven for it}: every seed's checkpoint of each learner, or a baseline (or best)."""
    out = {}
    for row in OBJECTIVES:
        found = sorted(str(p) for p in runs_dir.glob(f"{row}/seed*/checkpoint.*"))
        if found:
            out[row] = found
    if best is not None:
        out["cem (best)"] = [str(best)]
    out.update({name: [name] for name in BASELINES})
    return out


def diagnose(runs_dir: Path, best: Path | None, seeds: list[int], minutes: float, workers: int) -> dict:
    returns = tuple(sorted(set(OBJECTIVES.values())))
    named = policies(runs_dir, best)
    jobs, owners = [], []
    for name, paths in named.items():
        for i, seed in enumerate(seeds):
            path = paths[i % len(paths)]  # a learner's seeds in turn, one evaluation seed each
            jobs.append((evaluation.policy_overrides(path), seed, minutes * 60.0, {}, None, returns))
            owners.append(name)
    runs = evaluation.drives(jobs, workers)
    rows = {}
    for name in named:
        mine = [r for r, owner in zip(runs, owners, strict=True) if owner == name]
        rows[name] = {**evaluation.summary(mine),
                      "returns": {key: stats.estimate([r["returns"][key] for r in mine]).as_dict()
                                  for key in mine[0]["returns"]}}
    return {"seeds": seeds, "minutes": minutes, "objectives": {k: list(v) for k, v in OBJECTIVES.items()},
            "policies": {k: v for k, v in named.items()}, "rows": rows}


def table(result: dict) -> str:
    keys = [f"{reward}@{gamma:g}" for reward, gamma in sorted(set(map(tuple, result["objectives"].values())))]
    lines = ["| policy | seconds per crash | forward share | " + " | ".join(f"return {k}" for k in keys) + " |",
             "|---" * (3 + len(keys)) + "|"]
    for name, row in result["rows"].items():
        cells = [stats.format_estimate(stats.Estimate(**row["seconds_per_crash"]), 1),
                 stats.format_estimate(stats.Estimate(**row["forward_share"]), 2)]
        cells += [stats.format_estimate(stats.Estimate(**row["returns"][k]), 1) for k in keys]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "Against each learner's own objective (its greedy policy vs the best baseline by that measure):", ""]
    for learner, (reward, gamma) in result["objectives"].items():
        name = learner if learner in result["rows"] else ("cem (best)" if learner == "cem" else None)
        if name not in result["rows"]:
            continue
        key = f"{reward}@{gamma:g}"
        own = result["rows"][name]["returns"][key]
        best = max(BASELINES, key=lambda b: result["rows"][b]["returns"][key]["mean"])
        other = result["rows"][best]["returns"][key]
        if other["low"] > own["high"]:
            verdict = "the optimisation fails: a baseline scores higher by the learner's own measure"
        elif own["low"] > other["high"]:
            verdict = "the objective does not ask for what we want: the learner's policy scores higher by its measure"
        else:
            verdict = "the intervals overlap: not settled"
        lines.append(f"- {name} ({key}): own {own['mean']:.1f} [{own['low']:.1f}, {own['high']:.1f}], best baseline "
                     f"{best} {other['mean']:.1f} [{other['low']:.1f}, {other['high']:.1f}]: {verdict}.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="writes OUT.json and OUT.md")
    p.add_argument("--runs", type=Path, default=SWEEP_RUNS, help=f"the sweep's runs folder ({SWEEP_RUNS})")
    p.add_argument("--best", type=Path, default=None, help="a cem checkpoint to add (docs/results/best/policy.npz)")
    p.add_argument("--seeds", default="100-109", help="evaluation seeds (100-109)")
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    from sim_bridge.sweep.grid import parse_seeds

    result = diagnose(args.runs, args.best, list(parse_seeds(args.seeds)), args.minutes, args.workers)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.out.with_suffix(".json"), (json.dumps(result, indent=1) + "\n").encode())
    command = "python -m sim_bridge.diagnosis " + " ".join(argv if argv is not None else __import__("sys").argv[1:])
    atomic_write_bytes(args.out.with_suffix(".md"), (f"`{command}`\n\n" + table(result)).encode())
    print(table(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
