"""`qpicar evaluate`: greedy evaluation of a checkpoint or a baseline, headless, over seeds (msg_notes/evaluate.md)."""
import json
from pathlib import Path

# The table's columns: (summary key, digits), in the order of its header.
COLUMNS = (("seconds_per_crash", 1), ("crash_free_s", 1), ("crashes", 1), ("forward_share", 3))


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="greedy evaluation of a checkpoint or a baseline over seeds: seconds per crash, crash-free time, "
        "forward share, with 95 %% intervals",
        description="Drive POLICY greedily (learn=false) for --minutes simulated minutes on every seed, headless "
        "(the nodes' own tick path), in parallel; print a table and optionally write JSON. POLICY is a "
        "checkpoint path (Q-table, DQN or cem) or a baseline name (reactive, full_left, random). See "
        "msg_notes/evaluate.md.",
    )
    p.add_argument("policy", metavar="POLICY", help="checkpoint path, or reactive / full_left / random")
    p.add_argument("--profile", default="car", help="sim fidelity profile (car)")
    p.add_argument("--seeds", default="100-109", help="a range 100-109, a list 1,4,7 or one seed 101 (100-109)")
    p.add_argument("--minutes", type=float, default=10.0, help="simulated minutes per seed (10)")
    p.add_argument("--perturb", default=None, metavar="NAME", help="a case of the stress set (sim_bridge/stress.py)")
    p.add_argument("--workers", type=int, default=2, help="headless drive processes (2)")
    p.add_argument("--ros", action="store_true", help="drive through the ROS graph (every node its own process, "
                   "one seed at a time) instead of headless")
    p.add_argument("--returns", nargs="+", default=[], metavar="REWARD:GAMMA",
                   help="also the mean discounted return per decision under these rewards and discounts, e.g. "
                   "original:0.3 report_text:0.9 (the diagnosis of msg_notes/evaluate.md)")
    p.add_argument("--json", type=Path, default=None, metavar="OUT", help="write the runs and the summary here")
    p.set_defaults(func=run)


def sim_overrides(profile: str, perturb: str | None) -> dict:
    sim = {"profile": profile}
    if perturb is not None:
        from sim_bridge import stress

        sim.update(stress.overrides(perturb)["sim"])
    return sim


def parse_returns(items) -> list[tuple[str, float]]:
    from qpicar_ros.learning.reward import REWARDS

    pairs = []
    for item in items:
        name, _, gamma = item.partition(":")
        if name not in REWARDS or not 0.0 <= float(gamma or "nan") <= 1.0:
            raise ValueError(f"--returns {item!r}: expected REWARD:GAMMA with REWARD one of {', '.join(REWARDS)} "
                             "and GAMMA in 0..1")
        pairs.append((name, float(gamma)))
    return pairs


def run(args) -> int:
    from qpicar_ros.learning.checkpoint import CheckpointError
    from sim_bridge.evaluation import evaluate
    from sim_bridge.reports.stats import Estimate, format_estimate
    from sim_bridge.sweep.grid import SweepError, parse_seeds

    try:
        # One number is that seed (`--seeds 101`), not the sweep's count of seeds from 0.
        seeds = (int(args.seeds),) if args.seeds.strip().isdigit() else parse_seeds(args.seeds)
        result = evaluate(args.policy, seeds, args.minutes, sim_overrides(args.profile, args.perturb), args.workers,
                          parse_returns(args.returns), "ros" if args.ros else "headless")
    except (CheckpointError, SweepError, KeyError, ValueError) as err:
        print(f"qpicar evaluate: {err}")
        return 2
    result["perturb"] = args.perturb
    s = result["summary"]
    print(f"{args.policy} on {args.profile}{' + ' + args.perturb if args.perturb else ''}: {len(seeds)} seeds x "
          f"{args.minutes:g} simulated min, {result['path']}, mean ± half-width [95 % CI]")
    print("| seconds per crash | crash-free time (s) | crashes (per seed) | forward share |")
    print("|---|---|---|---|")
    cells = [format_estimate(Estimate(**s[key]), digits) for key, digits in COLUMNS]
    print(f"| {' | '.join(cells)} |")
    for key in (k for k in s if k.startswith("return:")):
        print(f"mean discounted return per decision, {key[len('return:'):]}: {format_estimate(Estimate(**s[key]))}")
    if args.json is not None:
        from qpicar_ros.core.atomic_io import atomic_write_bytes

        atomic_write_bytes(args.json, (json.dumps(result, indent=1) + "\n").encode())
        print(f"wrote {args.json}")
    return 0

