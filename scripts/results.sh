#!/usr/bin/env bash
# The committed evidence: run the full experiment into docs/results on both simulator profiles (car, the default,
# and ideal), with every learner and baseline, then regenerate the README's results section from
# docs/results/results.json. Extra arguments go to `qpicar experiment` (e.g. --seed 1).
# The previous docs/results is replaced only when git holds all of it (git checkout -- docs/results brings it back);
# docs/results/sweep (qpicar sweep's committed results) is kept as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh requirements.txt
keep=""
if [ -e docs/results ]; then
  if [ -n "$(git status --porcelain -- docs/results)" ]; then
    echo "scripts/results.sh: docs/results has files git does not hold; commit or move them first" >&2
    exit 1
  fi
  if [ -e docs/results/sweep ]; then
    keep="$(mktemp -d)"
    mv docs/results/sweep "$keep/sweep"
    trap 'mkdir -p docs/results && mv "$keep/sweep" docs/results/sweep && rmdir "$keep"' EXIT
  fi
  rm -rf docs/results
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST  # the experiment claims a free ROS_DOMAIN_ID per run
.venv/bin/qpicar experiment --out docs/results --profiles car,ideal "$@"
.venv/bin/python -m sim_bridge.reports.readme_results README.md docs/results/results.json
echo "docs/results and README.md updated: review, then git add -A docs/results README.md"
