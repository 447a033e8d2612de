#!/usr/bin/env bash
# The test command: bootstrap .venv with the test requirements, lint, run pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh requirements-test.txt
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST  # DDS never leaves loopback; conftest claims a free ROS_DOMAIN_ID
.venv/bin/ruff check .
.venv/bin/python -m pytest "$@"
