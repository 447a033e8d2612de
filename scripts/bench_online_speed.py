"""Issue 20's speed line: training in the new mode through the ROS graph is no slower than DQN (ReLU) through it.

    .venv/bin/python scripts/bench_online_speed.py [--seeds 10] [--minutes 15] [--json FILE [--quick]]

The new mode is the online budget's DQN, the configuration of docs/results/online/every4.yaml (input=car, the
task reward, n-step 4, 64-64, replay, reactive-guided exploration, a mini-batch every 4 transitions); beside it
the report's DQN (ReLU) row. Per
seed both train `--minutes` simulated minutes through the sim graph (sim_bridge.experiment.run.train, path `ros`,
every node its own process), each in a fresh process of this .venv, their order turning with the seed, so the
machine's load hits both alike. The measure is each seed's ratio of run wall times (new / ReLU), its geometric
mean over the seeds deciding the line in this run: no slower when it is at most 1.
"""
import argparse
import math
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

from bench_graph_train import geomean, interleaved, measure  # noqa: E402
from bench_record import write_record  # noqa: E402

from qpicar_ros.ros import ros_env  # noqa: E402
from sim_bridge.reports.stats import bootstrap_ci  # noqa: E402

ONLINE_FILE = ROOT / "docs/results/online/every4.yaml"
ARMS = ("dqn_relu", "online")

# One training in a process of its own; prints one JSON line.
TRAIN = """
import json, sys, tempfile
from dataclasses import replace
from pathlib import Path
from sim_bridge.experiment.run import train
from sim_bridge.sweep.grid import Configuration, spec_from_yaml
arm, seed, minutes, online_file = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
if arm == "online":
    (config,) = spec_from_yaml(Path(online_file).read_text(), online_file).configurations
else:
    config = Configuration(name=arm, row=arm, minutes=minutes)
config = replace(config, minutes=minutes)
with tempfile.TemporaryDirectory(prefix="qpicar_bench_online_") as run_dir:
    o = train(config.spec(seed), Path(run_dir), "ros", extra_overrides=config.node_extra() or None)
print(json.dumps({"configuration": config.name, "wall_s": o.wall_time, "sim_s": o.sim_time, "speedup": o.speedup,
                  "crashes": o.summary.crashes, "lockstep": o.lockstep}))
"""


def summarise(rounds: list[dict], minutes: float) -> dict:
    ratios = [r["online"]["wall_s"] / r["dqn_relu"]["wall_s"] for r in rounds]
    # The spread over seeds: the 95 % bootstrap interval of the mean log ratio, as a ratio (sim_bridge.reports.stats)
    low, high = bootstrap_ci([math.log(x) for x in ratios])
    return {"minutes": minutes, "online_file": str(ONLINE_FILE.relative_to(ROOT)), "arms": list(ARMS),
            "rounds": rounds, "ratio_per_seed": ratios, "ratio_geomean": geomean(ratios),
            "ratio_geomean_ci95": [math.exp(low), math.exp(high)],
            "median_wall_s": {a: statistics.median(r[a]["wall_s"] for r in rounds) for a in ARMS},
            "no_slower_in_run": geomean(ratios) <= 1.0}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10, help="training seeds 0..N-1 (each arm once per seed)")
    parser.add_argument("--minutes", type=float, default=15.0, help="simulated minutes per training run")
    parser.add_argument("--json", type=Path, help="also write the numbers, command, date, machine and commit here")
    parser.add_argument("--quick", action="store_true", help="--json: mark the record as a shortened run")
    args = parser.parse_args()
    ros_env.localhost_only()  # each training claims a ROS domain of its own

    def train_one(seed: int, arm: str) -> dict:
        r = measure(TRAIN, ROOT, {}, arm, str(seed), str(args.minutes), str(ONLINE_FILE))
        print(f"seed {seed} {arm} ({r['configuration']}): {r['sim_s'] / 60:.1f} simulated min in {r['wall_s']:.1f} s, "
              f"{r['crashes']} crashes", flush=True)
        return r

    numbers = summarise(interleaved(args.seeds, train_one, ARMS), args.minutes)
    print(f"wall time online / DQN (ReLU) per seed: {', '.join(f'{x:.2f}' for x in numbers['ratio_per_seed'])}; "
          f"geometric mean {numbers['ratio_geomean']:.2f}: "
          f"[{numbers['ratio_geomean_ci95'][0]:.2f}, {numbers['ratio_geomean_ci95'][1]:.2f}] (95 % CI over seeds): "
          f"{'no slower' if numbers['no_slower_in_run'] else 'slower'} in this run")
    write_record(args.json, "online_speed", numbers, args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
