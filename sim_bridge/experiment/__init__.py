"""The report's experiment in simulation: train each row, evaluate it greedily, tabulate (msg_notes/experiment.md).

specs.py         the rows (RunSpec, report_specs) and the parameters each node of a run gets
run.py           train one row, evaluate a policy, run the whole experiment into a results folder
headless_runs.py a row without ROS (sim_bridge.headless)
ros_runs.py      a row through the ROS graph: as processes or in one executor (in_process.py), in a
                 ROS domain of its own (ros_domain.py), memory from /proc (memory.py)
outcome.py       what a run reports: RunProgress while it runs, RunOutcome / EvalOutcome and their records
The tables, results.json and figures are sim_bridge/reports/results_report.py's; progress lines are the CLI's
(sim_bridge/commands/progress.py).
"""
from sim_bridge.experiment.outcome import EvalOutcome, RunOutcome, RunProgress
from sim_bridge.experiment.run import ExperimentResult, evaluate, evaluate_policy, run_experiment, train
from sim_bridge.experiment.specs import PATHS, RunSpec, baseline_specs, node_overrides, report_specs

__all__ = ["PATHS", "EvalOutcome", "ExperimentResult", "RunOutcome", "RunProgress", "RunSpec", "baseline_specs",
           "evaluate", "evaluate_policy", "node_overrides", "report_specs", "run_experiment", "train"]
