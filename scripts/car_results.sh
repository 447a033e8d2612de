#!/usr/bin/env bash
# The car learner's committed evidence (docs/results/best): train the cem policy in the simulator (30 minutes of
# 2 cores, counted in CPU time), evaluate it and the baselines greedily on the held-out seeds, on the car profile and on every
# stress case, and the policy once through the ROS graph; the online learners (75 simulated minutes per seed);
# then render the card and the README's section.
#   bash scripts/car_results.sh            # everything
#   bash scripts/car_results.sh --eval     # keep docs/results/best/policy.npz, redo the evaluations
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh requirements.txt
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST  # the ROS evaluation claims a free ROS_DOMAIN_ID per run
best=docs/results/best
seeds=100-109
if [ "${1:-}" != "--eval" ]; then
  .venv/bin/qpicar train-policy --out "$best" --budget-minutes 30 --workers 2 --seed 0 --on-reactive \
    --pillar-share 0.5 --pillars-from 20 --min-forward 0.15 --forward-penalty 30 --floor-from 20 --overwrite
fi
mkdir -p "$best/eval"
evaluate() {  # NAME POLICY CASE [extra options]
  local name=$1 policy=$2 case=$3; shift 3
  local perturb=(); [ "$case" = car ] || perturb=(--perturb "$case")
  .venv/bin/qpicar evaluate "$policy" --profile car --seeds "$seeds" --minutes 10 "${perturb[@]}" "$@" \
    --json "$best/eval/${name}_${case}.json"
}
for name in reactive full_left random; do evaluate "$name" "$name" car; done
evaluate best "$best/policy.npz" car
for case in $(.venv/bin/python -c 'from sim_bridge import stress; print(" ".join(stress.names()))'); do
  evaluate best "$best/policy.npz" "$case"
  evaluate reactive reactive "$case"
done
.venv/bin/qpicar evaluate "$best/policy.npz" --profile car --seeds "$seeds" --minutes 10 --ros \
  --json "$best/eval/best_car_ros.json"
# The online budget: 75 simulated minutes per training seed through the agent's own code, each final policy
# evaluated like the rows above (docs/results/online/eval/<configuration>_seed<i>.json).
# forward.yaml: the DQN with the task_forward chosen on the tuning seeds (docs/results/online/tuning/tuning.yaml says
# how; its sweeps are not rerun here); every4.yaml: the same with a mini-batch every 4 transitions, the online mode
# (its choice: docs/results/online/train_frequency/README.md).
online=docs/results/online
if [ "${1:-}" != "--eval" ]; then
  .venv/bin/qpicar sweep --file "$online/online.yaml" --out "$online" --workers 2 --no-figures
  .venv/bin/qpicar sweep --file "$online/forward.yaml" --out "$online/forward" --workers 2 --no-figures
  .venv/bin/qpicar sweep --file "$online/every4.yaml" --out "$online/every4" --workers 2 --no-figures
fi
mkdir -p "$online/eval"
for checkpoint in "$online"/runs/*/seed*/checkpoint.* "$online"/{forward,every4}/runs/*/seed*/checkpoint.*; do
  [ -e "$checkpoint" ] || continue
  seed_dir=$(dirname "$checkpoint"); configuration=$(basename "$(dirname "$seed_dir")")
  .venv/bin/qpicar evaluate "$checkpoint" --profile car --seeds "$seeds" --minutes 10 \
    --json "$online/eval/${configuration}_$(basename "$seed_dir").json"
done
.venv/bin/python -m sim_bridge.car_results README.md "$best"
echo "$best and README.md updated: review, then git add -A $best README.md"
