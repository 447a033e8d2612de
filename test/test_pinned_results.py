"""Behaviour pinned across refactors: a seeded headless run and a seeded quick experiment give the same numbers.

test/data/pinned_results.json holds what both gave before issue 21's moves; wall times, memory, dates and the
machine are left out (they differ from run to run). After a change that is meant to alter behaviour, write the
file anew with `QPICAR_REPIN=1 pytest test/test_pinned_results.py` and say why in the commit.
"""
import json
import os
from pathlib import Path

import pytest

from qpicar_ros.core.crashlog import read_crash_log
from sim_bridge.experiment import report_specs, run_experiment
from sim_bridge.headless import HeadlessRun

pytestmark = pytest.mark.slow

PINNED = Path(__file__).parent / "data" / "pinned_results.json"
# Keys whose values are timings, memory or the machine, not behaviour.
UNPINNED = {"date", "machine", "total_wall_s", "wall_time_s", "speedup", "peak_rss_mb", "graph_rss_mb",
            "wall_time", "command"}


def behaviour(value):
    """value without UNPINNED keys, floats rounded to 9 digits (the JSON round trip)."""
    if isinstance(value, dict):
        return {k: behaviour(v) for k, v in value.items() if k not in UNPINNED}
    if isinstance(value, list):
        return [behaviour(v) for v in value]
    return round(value, 9) if isinstance(value, float) else value


def headless_run(folder: Path) -> dict:
    overrides = {"sim": {"seed": 11}, "recovery": {"seed": 12, "crash_log": str(folder / "crash_log.csv")},
                 "agent": {"algorithm": "dqn", "seed": 13, "checkpoint": str(folder / "checkpoint.pt")}}
    run = HeadlessRun(overrides)
    run.run_until(90.0)
    run.close()
    rows = read_crash_log(folder / "crash_log.csv")
    return {"crashes": run.crashes, "crash_log": [[r.episode, r.start_time, r.end_time] for r in rows]}


def quick_experiment(folder: Path) -> dict:
    specs = report_specs(0.5, 0.5, seed=3, only=("qtable", "dqn_relu", "dqn_modern"))
    run_experiment(specs, folder / "results", "pinned", path="headless", eval_runs=1, eval_minutes=0.25,
                   figures=False)
    return json.loads((folder / "results" / "results.json").read_text())


def test_a_seeded_headless_run_and_a_seeded_quick_experiment_give_the_pinned_results(tmp_path):
    (tmp_path / "headless").mkdir()
    got = behaviour({"headless_run": headless_run(tmp_path / "headless"),
                     "quick_experiment": quick_experiment(tmp_path)})
    if os.environ.get("QPICAR_REPIN") == "1":
        PINNED.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    assert got == json.loads(PINNED.read_text())
