#!/usr/bin/env bash
# The committed evidence: run the full experiment into docs/results, then regenerate the README's results
# section from docs/results/results.json. Extra arguments go to `qpicar experiment` (e.g. --seed 1).
# The previous docs/results is replaced only when git holds all of it (git checkout -- docs/results brings it back).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh requirements.txt
if [ -e docs/results ]; then
  if [ -n "$(git status --porcelain -- docs/results)" ]; then
    echo "scripts/results.sh: docs/results has files git does not hold; commit or move them first" >&2
    exit 1
  fi
  rm -rf docs/results
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST  # the experiment claims a free ROS_DOMAIN_ID per run
.venv/bin/qpicar experiment --out docs/results "$@"
.venv/bin/python -m qpicar_ros.readme_results README.md docs/results/results.json
echo "docs/results and README.md updated: review, then git add -A docs/results README.md"
