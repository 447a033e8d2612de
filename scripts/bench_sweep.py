#!/usr/bin/env python3
"""Benchmark `qpicar sweep`: one sweep of N headless runs on 1 and 2 local workers and on a local Ray.

    .venv/bin/python scripts/bench_sweep.py [--runs 8] [--row dqn_relu] [--minutes 30] [--no-ray]
        [--json FILE [--quick]]

Each backend runs the same sweep (one configuration, N seeds, a greedy point only after training) into a
fresh folder, timed from the call to the last saved record, start-up of the workers (or of Ray) included.
Printed side by side: simulated training seconds per wall second, runs per hour, the parallel efficiency
of 2 workers (1 worker's wall / (2 x 2 workers' wall)), and Ray's overhead per run against 2 local workers
(its start-up separately). The runs' results are checked to be identical on every backend.
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_record import write_record  # noqa: E402

from sim_bridge.sweep.backends import LocalBackend, RayBackend  # noqa: E402
from sim_bridge.sweep.grid import Configuration, SweepSpec  # noqa: E402
from sim_bridge.sweep.scheduler import open_store, run_sweep  # noqa: E402


def bench(name: str, backend, spec: SweepSpec, root: Path) -> dict:
    started = time.monotonic()
    outcome = run_sweep(open_store(root / name, spec), backend, progress=False)
    wall = time.monotonic() - started
    if outcome.failed:
        raise RuntimeError(f"{name}: runs failed: {outcome.failed}")
    sim = sum(r["timing"]["sim_s"] for r in outcome.records)
    run_wall = [r["timing"]["wall_s"] for r in outcome.records]
    return {"backend": name, "workers": backend.slots, "runs": len(outcome.records), "wall_s": wall,
            "sim_s_per_wall_s": sim / wall, "runs_per_hour": len(outcome.records) / wall * 3600.0,
            "mean_run_wall_s": sum(run_wall) / len(run_wall),
            # Wall time not spent inside a run: worker (or Ray) start-up, scheduling, idle slots at the end.
            "outside_runs_s": wall - sum(run_wall) / backend.slots,
            "results": {(r["configuration"], r["seed"]): r["result"] for r in outcome.records}}


def ray_startup_s(workers: int) -> float:
    """Wall s of ray.init + ray.shutdown with nothing to run (part of the Ray sweep's wall time)."""
    started = time.monotonic()
    with RayBackend(workers):
        pass
    return time.monotonic() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=8, help="seeds in the sweep (8)")
    parser.add_argument("--row", default="dqn_relu", help="experiment row (dqn_relu)")
    parser.add_argument("--minutes", type=float, default=30.0, help="simulated training minutes per run (30)")
    parser.add_argument("--no-ray", action="store_true", help="local workers only")
    parser.add_argument("--json", type=Path, help="also write the numbers, command, date, machine and commit here")
    parser.add_argument("--quick", action="store_true", help="--json: mark the record as a shortened run")
    args = parser.parse_args()
    spec = SweepSpec((Configuration(args.row, args.row, args.minutes),), tuple(range(args.runs)),
                     curve_every_min=0.0, eval_minutes=1.0)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_sweep-") as tmp:
        root = Path(tmp)
        rows.append(bench("local", LocalBackend(1), spec, root / "w1"))
        rows.append(bench("local", LocalBackend(2), spec, root / "w2"))
        ray_start = None
        if not args.no_ray:
            try:
                import ray  # noqa: F401
            except ImportError:
                print("ray is not installed: the Ray column is left out (pip install '.[ray]')", file=sys.stderr)
            else:
                ray_start = ray_startup_s(2)
                rows.append(bench("ray", RayBackend(2), spec, root / "ray"))
    same = all(r["results"] == rows[0]["results"] for r in rows)
    one, two = rows[0], rows[1]
    efficiency = one["wall_s"] / (2 * two["wall_s"])
    print(f"Sweep of {args.runs} headless runs of {args.row}, {args.minutes:g} simulated min each; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the end.\n")
    print("| backend | workers | wall (s) | simulated s / wall s | runs per hour | mean wall per run (s) | "
          "wall outside runs (s) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['backend']} | {r['workers']} | {r['wall_s']:.1f} | {r['sim_s_per_wall_s']:.0f} | "
              f"{r['runs_per_hour']:.0f} | {r['mean_run_wall_s']:.1f} | {r['outside_runs_s']:.1f} |")
    print(f"\nParallel efficiency, 2 local workers: {efficiency:.0%} (target >= 80 %)")
    out = {"runs": args.runs, "row": args.row, "minutes": args.minutes, "identical_results": same,
           "parallel_efficiency_2": efficiency, "backends": [{k: v for k, v in r.items() if k != "results"}
                                                              for r in rows]}
    if len(rows) == 3:
        overhead = (rows[2]["wall_s"] - two["wall_s"]) / args.runs
        print(f"Ray: {overhead:+.2f} s of wall time per run against 2 local workers, start-up and shutdown "
              f"included (ray.init + shutdown alone: {ray_start:.1f} s, i.e. "
              f"{(rows[2]['wall_s'] - two['wall_s'] - ray_start) / args.runs:+.2f} s per run without it)")
        out |= {"ray_overhead_per_run_s": overhead, "ray_startup_s": ray_start}
    print(f"Per-run results identical on every backend: {'yes' if same else 'NO'}")
    write_record(args.json, "sweep", out, args.quick)
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
