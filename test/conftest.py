"""Shared fixtures: every test process runs DDS on localhost in a domain of its own."""
import dis
import inspect
import os
import sys
import time

import pytest

from qpicar_ros.ros.ros_env import claim_domain_id, localhost_only

# Before any rclpy context exists: rclpy reads both at init.
localhost_only()
os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())


@pytest.fixture
def ros_context():
    """A fresh rclpy context, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


@pytest.fixture
def executor(ros_context):
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


@pytest.fixture
def spin_until(executor):
    """spin_until(predicate, timeout=5.0) -> bool: spin the executor until predicate() holds."""

    def _spin_until(predicate, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            executor.spin_once(timeout_sec=0.01)
        return predicate()

    return _spin_until


@pytest.fixture(scope="session")
def colcon_install(tmp_path_factory):
    """The package built by colcon in a workspace outside the checkout (test/colcon_ws.py); its install prefix."""
    from colcon_ws import build

    return build(tmp_path_factory.mktemp("colcon"))


# Markers (pytest.ini): `pytest -m unit` is the inner loop. What a test reaches decides its markers, so a new test
# is sorted without anyone marking it: `ros` if it uses an rclpy context (the fixtures above) or reaches rclpy, a
# message package or a module that imports them; `integration` if it starts processes (subprocess, the launcher,
# a colcon build) or drives the `qpicar` command; `unit` is the rest. What the code under test does inside (a sweep
# through the graph, a training run) is not seen, so MARKED names those tests, and the ones that take a second or
# more (measured), here rather than in each file.
ROS_FIXTURES = {"ros_context", "executor", "spin_until"}
PROCESS_FIXTURES = {"colcon_install"}
PROCESS_MODULES = ("subprocess", "multiprocessing", "qpicar_ros.ros.launcher", "qpicar_ros.cli.main")
MARKED = {
    "test_experiment.py::test_a_headless_experiment_writes_every_output_file": ("slow",),
    "test_experiment.py::test_headless_and_the_ros_graph_as_processes_agree_statistically": ("integration", "slow"),
    "test_experiment.py::test_headless_and_the_ros_graph_in_one_executor_give_the_same_run": ("ros", "slow"),
    "test_experiment.py::test_the_core_reports_progress_through_callbacks_and_the_cli_draws_it": ("slow",),
    "test_sweep.py::test_a_sweep_through_the_ros_graph_runs_every_node_as_a_process": ("integration", "slow"),
    "test_sweep.py::test_an_interrupted_sweep_resumes_without_re_running_finished_runs": ("slow",),
    "test_sweep.py::test_the_ray_backend_gives_the_same_results_as_local_workers": ("integration", "slow"),
    "test_sweep.py::test_two_local_workers_give_the_same_results_as_one": ("integration", "slow"),
    "test_sweep.py::test_a_sweep_runs_every_configuration_on_every_seed_with_its_learning_curve": ("slow",),
    "test_sweep.py::test_training_results_are_the_same_with_and_without_a_learning_curve": ("slow",),
    "test_baselines_eval.py::test_a_baseline_through_the_ros_graph_in_one_executor_matches_headless": ("ros", "slow"),
    "test_baselines_eval.py::": ("slow",),
    "test_evaluate.py::test_train_policy_writes_a_checkpoint": ("slow",),
    "test_learning.py::test_learner_beats_threshold_random_policy_does_not": ("slow",),
    "test_delayed_reward.py::test_learner_enters_the_corridor": ("slow",),
    "test_run_trace.py::test_a_run_into_the_wall_is_traced_with_its_crashes_and_drawn": ("slow",),
    "test_checkpoint.py::test_round_trip_restores_values_counters_and_actions": ("slow",),
    "test_trajectory_plots.py::test_animation_is_a_gif": ("slow",),
    "test_trajectory_plots.py::test_figure_shows_the_arena": ("slow",),
    "test_faults_files.py::test_an_unknown_launch_argument_is_refused": ("slow",),
    "test_dqn.py::test_same_seed_gives_same_actions_and_weights": ("slow",),
    "test_cli_launchfiles.py::test_namespace_and_parameter_arguments_reach_the_nodes": ("slow",),
    "test_faults_process.py::test_a_launch_whose_node_could_not_save_exits_1": ("integration", "slow"),
    "test_headless.py::test_the_same_seeds_give_the_same_run": ("slow",),
    "test_headless.py::test_the_gym_env_given_the_same_seeds": ("slow",),
    "test_report_cli.py::test_figures_of_a_run_without_a_crash": ("slow",),
    "test_structure.py::test_no_module_over_350_lines": ("slow",),
}
TEST_DIR = os.path.dirname(os.path.abspath(__file__))


def _is_ros_module(name: str) -> bool:
    top = name.partition(".")[0]
    return top in ("rclpy", "launch", "launch_ros") or top.endswith(("_msgs", "_interfaces"))


def _imports_ros(module) -> bool:
    """module's globals hold rclpy, a message package or something taken from one."""
    for value in vars(module).values():
        name = value.__name__ if inspect.ismodule(value) else getattr(value, "__module__", None)
        if isinstance(name, str) and _is_ros_module(name):
            return True
    return False


def _code_names(code) -> tuple[set[str], set[str]]:
    """The global names code (and the functions nested in it) reads, and the modules it imports itself."""
    names, imported, module = set(code.co_names), set(), ""
    for instruction in dis.get_instructions(code):
        if instruction.opname == "IMPORT_NAME":
            module = instruction.argval
            imported.add(module)
        elif instruction.opname == "IMPORT_FROM":
            imported.add(f"{module}.{instruction.argval}")
    for const in code.co_consts:
        if inspect.iscode(const):
            more_names, more_imported = _code_names(const)
            names, imported = names | more_names, imported | more_imported
    return names, imported


def _reached_modules(function, seen=None) -> set[str]:
    """The modules whose objects function's code (and the test-directory helpers it calls) names."""
    seen = set() if seen is None else seen
    if function in seen or not hasattr(function, "__code__"):
        return set()
    seen.add(function)
    names, found = _code_names(function.__code__)
    for name in names:
        value = function.__globals__.get(name)
        if value is None:
            continue
        module = value.__name__ if inspect.ismodule(value) else getattr(value, "__module__", None)
        if not isinstance(module, str):
            continue
        found.add(module)
        source = getattr(sys.modules.get(module), "__file__", None) or ""
        if inspect.isfunction(value) and os.path.dirname(os.path.abspath(source)) == TEST_DIR:
            found |= _reached_modules(value, seen)
    return found


def _markers(item) -> set[str]:
    test_id = item.nodeid.rpartition("/")[2]
    found = {name for prefix, names in MARKED.items() if test_id.startswith(prefix) for name in names}
    function = getattr(item, "function", None)
    reached = _reached_modules(function) if function else set()
    fixtures = set(getattr(item, "fixturenames", ()))
    starts_processes = [m for m in reached if any(m == p or m.startswith(p + ".") for p in PROCESS_MODULES)]
    if fixtures & PROCESS_FIXTURES or starts_processes:
        found.add("integration")
    if fixtures & ROS_FIXTURES or any(_is_ros_module(m) or (m in sys.modules and _imports_ros(sys.modules[m]))
                                      for m in reached if m not in starts_processes):
        found.add("ros")
    return found or {"unit"}


def pytest_collection_modifyitems(items):
    for item in items:
        own = {mark.name for mark in item.iter_markers()}
        markers = _markers(item) - own
        if own & {"slow", "ros", "integration"}:  # marked in its file
            markers.discard("unit")
        for name in markers:
            item.add_marker(getattr(pytest.mark, name))
