#!/usr/bin/env bash
# The benchmarks: every scripts/bench_*.py with settings that finish in about 20 minutes on 2 cores, each writing
# its numbers, command line, date, machine and commit to docs/bench/*.json; then the README's benchmark section
# is regenerated from those files (python -m sim_bridge.reports.readme_results --section bench README.md docs/bench).
#   bash scripts/bench.sh           # the benchmark (run it on a machine that is otherwise quiet)
#   bash scripts/bench.sh --quick   # every measurement shortened (~1 min), marked "quick" in the JSON and README
# Side by side against an older tree: bash scripts/bench_compare.sh OLD_TREE NEW_TREE.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=()
if [ "${1:-}" = "--quick" ]; then
  quick=(--quick)
fi
[ -x .venv/bin/python ] || bash scripts/bootstrap.sh requirements.txt
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST  # every script claims a free ROS_DOMAIN_ID of its own
py=.venv/bin/python
out=docs/bench
mkdir -p "$out"
if [ ${#quick[@]} -eq 0 ]; then
  sim=(--seconds 5) record=(--seconds 4 --rounds 4) graph_record=(--rounds 20 --seconds 6) agent=(--states 3000)
  sweep=(--runs 8 --minutes 30) processes=(--runs 2) train=(--rounds 2 --starts 3) start_eval=(--rounds 3)
  online=(--seeds 10 --minutes 15)
else
  sim=(--seconds 1) record=(--seconds 1 --rounds 1) graph_record=(--rounds 2 --seconds 2) agent=(--states 300)
  sweep=(--runs 2 --minutes 0.5 --no-ray) processes=(--runs 1 --settle 1) train=(--minutes 2 --rounds 1 --starts 1)
  start_eval=(--rounds 1) online=(--seeds 1 --minutes 2)
fi
$py -u scripts/bench_graph_train.py "${train[@]}" --json "$out/graph_train.json" "${quick[@]}"
$py -u scripts/bench_online_speed.py "${online[@]}" --json "$out/online_speed.json" "${quick[@]}"
$py -u scripts/bench_start_eval.py "${start_eval[@]}" --json "$out/start_eval.json" "${quick[@]}"
$py -u scripts/bench_sim.py "${sim[@]}" --json "$out/sim.json" "${quick[@]}"
$py -u scripts/bench_sim.py --record "${record[@]}" --json "$out/sim_record.json" "${quick[@]}"
$py -u scripts/bench_graph_record.py "${graph_record[@]}" --json "$out/graph_record.json" "${quick[@]}"
$py -u scripts/bench_graph_record.py "${graph_record[@]}" --recorder-cpu 1 --json "$out/graph_record_own_cpu.json" \
  "${quick[@]}"
$py -u scripts/bench_agent.py "${agent[@]}" --json "$out/agent.json" "${quick[@]}"
$py -u scripts/bench_sweep.py "${sweep[@]}" --json "$out/sweep.json" "${quick[@]}"
$py -u scripts/bench_processes.py "${processes[@]}" --json "$out/processes.json" "${quick[@]}"
$py -m sim_bridge.reports.readme_results --section bench README.md "$out"
echo "$out and README.md updated: review, then git add $out README.md"
