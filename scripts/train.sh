#!/usr/bin/env bash
# The main job: bootstrap .venv, then train in the simulator through the ROS graph.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh requirements.txt
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST  # the experiment claims a free ROS_DOMAIN_ID per run
exec .venv/bin/qpicar experiment --quick "$@"
