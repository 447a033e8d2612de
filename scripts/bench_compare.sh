#!/usr/bin/env bash
# The speed of two source trees side by side on this machine at the same time, each on its own CPU with its own
# .venv: bench_sim.py and bench_agent.py of each tree, both printed with new/old (scripts/bench_compare.py).
#   bash scripts/bench_compare.sh OLD_TREE NEW_TREE [--seconds 5] [--states 3000] [--rounds 2] [--no-agent]
# e.g. an older commit: git worktree add /tmp/old COMMIT && (cd /tmp/old && bash scripts/test.sh test/test_shared.py)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
python="$here/../.venv/bin/python"  # this tree's; the script itself needs only the standard library
[ -x "$python" ] || python=python3
exec "$python" "$here/bench_compare.py" "$@"
