"""The layout rules of the code base: a ROS-free core, one-way dependencies, nodes that never import each other."""
import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The core: everything the headless runner, the Gymnasium env and the unit tests use without ROS.
CORE_MODULES = (
    "sim_bridge.world", "sim_bridge.world_config", "sim_bridge.fidelity_models", "sim_bridge.sonar",
    "sim_bridge.headless", "sim_bridge.gym_env", "sim_bridge.calibration",
    "sim_bridge.calibration_drive",
    "qpicar_ros.message_records", "qpicar_ros.outputs", "qpicar_ros.layout", "qpicar_ros.car_model",
    "qpicar_ros.discretise",
    "qpicar_ros.sonar_input", "qpicar_ros.recovery", "qpicar_ros.recovery_gate", "qpicar_ros.crashlog",
    "qpicar_ros.crash_stats", "qpicar_ros.paths", "qpicar_ros.atomic_io", "qpicar_ros.graphs", "qpicar_ros.tick",
    "qpicar_ros.params", "qpicar_ros.node_params", "sim_bridge.sim_params",
    "qpicar_ros.learning.agent", "qpicar_ros.learning.dqn", "qpicar_ros.learning.qlearning",
    "qpicar_ros.learning.reward", "qpicar_ros.learning.observation", "qpicar_ros.learning.checkpoint",
)
# Modules under qpicar_ros/ that still import sim_bridge, until they move there (issue 10: the experiment split).
BLOCK_ROS = """
import importlib.abc, sys

class BlockRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.partition(".")[0]
        if top in ("rclpy", "rcl_interfaces", "launch", "launch_ros", "ament_index_python") or top.endswith("_msgs"):
            raise ImportError(f"ROS module {name} imported by the core")
        return None

sys.meta_path.insert(0, BlockRos())
"""


def test_the_core_imports_without_rclpy_or_any_message_package():
    imports = "".join(f"import {m}\n" for m in CORE_MODULES)
    check = "assert not [m for m in sys.modules if m.partition('.')[0] == 'rclpy' or m.endswith('_msgs')]\n"
    result = subprocess.run([sys.executable, "-c", BLOCK_ROS + imports + check], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_the_blocker_does_block_ros():
    result = subprocess.run([sys.executable, "-c", BLOCK_ROS + "import qpicar_ros.messages\n"], cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode != 0 and "ROS module std_msgs" in result.stderr


# A string that names one of our modules ("sim_bridge.sim_node", "pkg.mod:function"): importlib's way in.
STRING_IMPORT = re.compile(r"(qpicar_ros|sim_bridge)(\.\w+)+(:\w+)?")


def imported_modules(path: Path) -> set[str]:
    """The modules path imports: import statements, and string constants naming a module (importlib)."""
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and STRING_IMPORT.fullmatch(node.value):
            names.add(node.value.partition(":")[0])
    return names


def setup_entry_points() -> dict[str, list[str]]:
    """setup.py's entry_points literal: group -> ["name = module[:function]", ...]."""
    for node in ast.walk(ast.parse((ROOT / "setup.py").read_text())):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no entry_points")


def test_imported_modules_sees_string_imports(tmp_path):
    source = tmp_path / "m.py"
    source.write_text('import os\nNODE = "sim_bridge.sim_node"\nMAIN = "qpicar_ros.cli:main"\n'
                      'TEXT = "sim_bridge and more"\n')
    assert imported_modules(source) == {"os", "sim_bridge.sim_node", "qpicar_ros.cli"}


def test_every_entry_point_names_a_module_of_the_tree_and_every_lab_verb_is_registered():
    groups = setup_entry_points()
    targets = [entry.partition("=")[2].strip().partition(":")[0] for entries in groups.values() for entry in entries]
    assert [t for t in targets if not (ROOT / (t.replace(".", "/") + ".py")).is_file()] == []
    verbs = {p.stem for p in (ROOT / "sim_bridge" / "commands").glob("*.py") if "def register(" in p.read_text()}
    assert {t.rpartition(".")[2] for t in targets if t.startswith("sim_bridge.commands.")} == verbs


def python_files(package: str):
    return sorted(p for p in (ROOT / package).rglob("*.py"))


def test_qpicar_ros_never_imports_sim_bridge():
    """sim_bridge (the simulated car) builds on qpicar_ros (the car's software), never the other way: neither by
    an import statement nor by a module named in a string (importlib); the lab's verbs come by entry points."""
    offenders = [str(p.relative_to(ROOT)) for p in python_files("qpicar_ros")
                 if any(m.partition(".")[0] == "sim_bridge" for m in imported_modules(p))]
    assert offenders == []


def test_no_node_module_imports_another_node_module():
    nodes = [p for package in ("qpicar_ros", "sim_bridge") for p in python_files(package) if p.stem.endswith("_node")]
    assert len(nodes) == 6  # sim, discretiser, recovery, agent, hardware, recorder
    for path in nodes:
        others = [m for m in imported_modules(path) if m.rpartition(".")[2].endswith("_node")]
        assert not others, f"{path.name} imports {others}: shared wiring belongs in qpicar_ros/ros_wiring.py"


MAX_MODULE_LINES = 350  # issue 10: short obvious modules
MAX_FUNCTION_LINES = 50


def oversized(source: str) -> list[str]:
    """The module (if longer than MAX_MODULE_LINES) and every function longer than MAX_FUNCTION_LINES in source."""
    found = []
    if len(source.splitlines()) > MAX_MODULE_LINES:
        found.append(f"module of {len(source.splitlines())} lines")
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                found.append(f"{node.name}() of {length} lines")
    return found


def test_oversized_finds_a_long_module_and_a_long_function():
    long_function = "def f():\n" + "    x = 1\n" * MAX_FUNCTION_LINES
    assert oversized(long_function) == [f"f() of {MAX_FUNCTION_LINES + 1} lines"]
    assert oversized("def f():\n" + "    x = 1\n" * (MAX_FUNCTION_LINES - 1)) == []
    assert oversized("x = 1\n" * (MAX_MODULE_LINES + 1)) == [f"module of {MAX_MODULE_LINES + 1} lines"]


def test_no_module_over_350_lines_and_no_function_over_50():
    files = [p for package in ("qpicar_ros", "sim_bridge", "scripts") for p in python_files(package)]
    assert len(files) > 50
    offenders = {str(p.relative_to(ROOT)): found for p in files if (found := oversized(p.read_text()))}
    assert offenders == {}
