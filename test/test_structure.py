"""The layout rules of the code base: a ROS-free core, one-way dependencies, nodes that never import each other."""
import ast
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def python_files(package: str):
    return sorted(p for p in (ROOT / package).rglob("*.py"))


def module_name(path: Path) -> str:
    """qpicar_ros/core/tick.py -> qpicar_ros.core.tick; a package's __init__.py -> the package."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


# What each sub-package of qpicar_ros/ may import besides the standard library and itself; its __init__.py says the
# same under "May import:". The lab (sim_bridge) and matplotlib are for no one: the car has neither.
@dataclass(frozen=True)
class Rule:
    packages: tuple[str, ...]  # the other sub-packages of qpicar_ros
    third_party: tuple[str, ...] | None  # top-level names outside qpicar_ros; None: any
    ros: bool = False  # rclpy, launch, launch_ros, ament_index_python and the message packages


RULES = {
    # ament_index_python: graphs.config_dir finds an installed share/ with it, imported inside the function.
    "core": Rule((), ("numpy", "yaml", "ament_index_python")),
    "learning": Rule(("core",), ("numpy", "torch")),  # torch only for a DQN: test_torch_is_imported_only_...
    "hardware": Rule(("core",), ("yaml",)),  # spidev, smbus2, gpiozero by name at run time (hardware/config.py)
    "ros": Rule(("core",), ("yaml",), ros=True),
    "recording": Rule(("core", "ros"), ("mcap",), ros=True),
    "nodes": Rule(("core", "learning", "ros", "hardware", "recording"), None, ros=True),  # never another node
    "cli": Rule(("core", "learning", "ros", "hardware", "recording", "nodes"), None, ros=True),
}
NEVER = ("sim_bridge", "matplotlib")
# Strings shaped like one of our modules that name none (imported_modules cannot tell).
NOT_MODULES = {"qpicar_ros.checkpoint"}  # learning/checkpoint.py's FORMAT: the checkpoint files' format name


def is_ros(top: str) -> bool:
    return top in ("rclpy", "launch", "launch_ros", "ament_index_python") or top.endswith(("_msgs", "_srvs",
                                                                                             "_interfaces"))


# What runs without ROS: the headless runner, the Gymnasium env and the unit tests use it. In qpicar_ros that is
# every module of a sub-package whose rule has no ROS, so the list cannot fall behind the tree.
ROS_FREE_PACKAGES = tuple(package for package, rule in RULES.items() if not rule.ros)
CORE_MODULES = (
    "sim_bridge.world", "sim_bridge.world_config", "sim_bridge.fidelity_models", "sim_bridge.sonar",
    "sim_bridge.headless", "sim_bridge.gym_env", "sim_bridge.calibration", "sim_bridge.calibration_drive",
    "sim_bridge.sim_params",
    *(module_name(p) for package in ROS_FREE_PACKAGES for p in python_files(f"qpicar_ros/{package}")),
)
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
    result = subprocess.run([sys.executable, "-c", BLOCK_ROS + "import qpicar_ros.ros.messages\n"], cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode != 0 and "ROS module std_msgs" in result.stderr


# A string that names one of our modules ("sim_bridge.sim_node", "pkg.mod:function") or matplotlib's: importlib's
# way in.
STRING_IMPORT = re.compile(r"(qpicar_ros|sim_bridge)(\.\w+)+(:\w+)?|matplotlib(\.\w+)*")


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
    source.write_text('import os\nNODE = "sim_bridge.sim_node"\nMAIN = "qpicar_ros.cli.main:main"\n'
                      'PLOT = "matplotlib.pyplot"\nTEXT = "sim_bridge and more"\n')
    assert imported_modules(source) == {"os", "sim_bridge.sim_node", "qpicar_ros.cli.main", "matplotlib.pyplot"}


def top_level_imports(path: Path) -> set[str]:
    """The modules path imports when it is imported: import statements outside its functions."""
    names: set[str] = set()
    pending = list(ast.parse(path.read_text()).body)
    while pending:
        node = pending.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)  # from package import module
        pending.extend(ast.iter_child_nodes(node))
    return names


def breaches(path: Path, package: str) -> list[str]:
    """What path, a module of sub-package `package`, imports against RULES[package]."""
    rule, found = RULES[package], []
    for name in sorted(imported_modules(path)):
        top, _, rest = name.partition(".")
        if top == "qpicar_ros":
            below = rest.partition(".")[0]
            if below in RULES and below != package and below not in rule.packages:
                found.append(name)
            elif below and below not in RULES and name not in NOT_MODULES:
                found.append(f"{name} (no sub-package)")
        elif top in NEVER:
            found.append(name)
        elif top in sys.stdlib_module_names or rule.third_party is None:
            continue
        elif top not in rule.third_party and not (rule.ros and is_ros(top)):
            found.append(name)
    return found


def test_breaches_sees_a_sub_package_out_of_bounds_a_third_party_module_and_the_lab(tmp_path):
    source = tmp_path / "m.py"
    source.write_text('import os\nimport numpy\nimport rclpy\nfrom qpicar_ros.core import tick\n'
                      'NODE = "qpicar_ros.nodes.agent_node"\nLAB = "sim_bridge.world"\nPLOT = "matplotlib"\n')
    assert breaches(source, "core") == ["matplotlib", "qpicar_ros.nodes.agent_node", "rclpy", "sim_bridge.world"]
    assert breaches(source, "cli") == ["matplotlib", "sim_bridge.world"]


def test_each_sub_package_imports_only_what_its_rule_allows():
    offenders = {str(p.relative_to(ROOT)): found for package in RULES for p in python_files(f"qpicar_ros/{package}")
                 if (found := breaches(p, package))}
    assert offenders == {}


def test_the_top_level_of_qpicar_ros_is_its_sub_packages_and_an_empty_init():
    entries = {p.name for p in (ROOT / "qpicar_ros").iterdir() if p.name != "__pycache__"}
    assert entries == {"__init__.py", *RULES} and len(entries) <= 12
    assert imported_modules(ROOT / "qpicar_ros" / "__init__.py") == set()


def may_import(package: str) -> str:
    """The "May import:" paragraph of the sub-package's docstring."""
    docstring = ast.get_docstring(ast.parse((ROOT / "qpicar_ros" / package / "__init__.py").read_text())) or ""
    return next((p for p in docstring.split("\n\n") if p.startswith("May import:")), "")


def test_each_sub_package_opens_with_what_lives_there_and_what_it_may_import():
    for package, rule in RULES.items():
        text = may_import(package)
        named = {*rule.packages, *(rule.third_party or ())}
        assert text and [n for n in sorted(named) if not re.search(rf"\b{n}\b", text)] == [], package


def test_torch_is_imported_only_when_a_dqn_needs_it():
    """Modules that import torch as they load (learning's DQN) are imported by no other module as it loads: a
    Q-table or cem agent, and every node before its learner is made, start without torch's seconds of import."""
    modules = {module_name(p): top_level_imports(p) for p in python_files("qpicar_ros")}
    with_torch = {m for m, names in modules.items() if any(n.partition(".")[0] == "torch" for n in names)}
    assert with_torch and all(m.startswith("qpicar_ros.learning.") for m in with_torch)
    assert {m: names & with_torch for m, names in modules.items() if m not in with_torch and names & with_torch} == {}


def names_a_module(name: str) -> bool:
    """name is a module or package of the tree, or an attribute of a module (a monkeypatch target)."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        path = ROOT.joinpath(*parts[:end])
        if path.with_suffix(".py").is_file():
            return True
        if (path / "__init__.py").is_file():
            return end == len(parts)
    return False


# An import in code inside a string (`python -c`, a script a test writes): it names modules too.
OURS = r"(?:qpicar_ros|sim_bridge)[\w.]*"
CODE_IMPORT = re.compile(rf"^[ \t]*(?:from ({OURS}) import ([\w ,]+)|import ({OURS}))", re.M)


def named_modules(path: Path) -> set[str]:
    """imported_modules, the imports of code inside its strings, and for `from <a qpicar_ros package> import name`
    the module `name` itself (the __init__.py files of qpicar_ros define nothing, so each name is a module)."""
    found = [(name, ()) for name in imported_modules(path)]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.module, tuple(alias.name for alias in node.names)))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            for match in CODE_IMPORT.finditer(node.value):
                names = tuple(n.split()[0] for n in (match[2] or "").split(",") if n.strip())
                found.append((match[1] or match[3], names))
    modules = set()
    for module, names in found:
        is_package = module.partition(".")[0] == "qpicar_ros" and (ROOT.joinpath(*module.split(".")) / "__init__.py"
                                                                   ).is_file()
        modules.update(f"{module}.{n}" for n in names) if is_package and names else modules.add(module)
    return modules


def test_named_modules_sees_a_module_imported_from_a_package_in_code_inside_a_string(tmp_path):
    source = tmp_path / "m.py"
    source.write_text('SCRIPT = "import sys\\nfrom qpicar_ros import graphs, launcher\\n"\n'
                      'from qpicar_ros.cli import main as cli\n')
    assert named_modules(source) == {"qpicar_ros.graphs", "qpicar_ros.launcher", "qpicar_ros.cli",
                                     "qpicar_ros.cli.main"}
    assert not names_a_module("qpicar_ros.graphs") and names_a_module("qpicar_ros.cli.main")


def test_every_module_named_in_code_or_a_string_exists():
    """After a move no import, importlib string, `-m` argument, monkeypatch target or script in a string names the
    old place."""
    files = [*(p for d in ("qpicar_ros", "sim_bridge", "test", "scripts", "launch") for p in python_files(d)),
             ROOT / "setup.py"]
    files.remove(Path(__file__).resolve())  # its examples name missing modules on purpose
    named = {(str(p.relative_to(ROOT)), m) for p in files for m in named_modules(p)
             if m.partition(".")[0] in ("qpicar_ros", "sim_bridge") and m not in NOT_MODULES}
    assert sorted((path, m) for path, m in named if not names_a_module(m)) == []


def test_every_entry_point_names_a_module_of_the_tree_and_every_lab_verb_is_registered():
    groups = setup_entry_points()
    targets = [entry.partition("=")[2].strip().partition(":")[0] for entries in groups.values() for entry in entries]
    assert [t for t in targets if not (ROOT / (t.replace(".", "/") + ".py")).is_file()] == []
    verbs = {p.stem for p in (ROOT / "sim_bridge" / "commands").glob("*.py") if "def register(" in p.read_text()}
    assert {t.rpartition(".")[2] for t in targets if t.startswith("sim_bridge.commands.")} == verbs


def test_the_car_s_console_scripts_enter_through_cli():
    """`ros2 run qpicar_ros <node>` and `qpicar` start in cli/, the one sub-package that may import every other."""
    scripts = [entry.partition("=")[2].strip() for entry in setup_entry_points()["console_scripts"]]
    ours = [s.partition(":")[0] for s in scripts if s.startswith("qpicar_ros.")]
    assert ours and [m for m in ours if not m.startswith("qpicar_ros.cli.")] == []


def test_qpicar_ros_never_imports_sim_bridge_or_matplotlib():
    """sim_bridge (the simulated car) builds on qpicar_ros (the car's software), never the other way: neither by
    an import statement nor by a module named in a string (importlib); the lab's verbs come by entry points."""
    offenders = [str(p.relative_to(ROOT)) for p in python_files("qpicar_ros")
                 if any(m.partition(".")[0] in NEVER for m in imported_modules(p))]
    assert offenders == []


def test_no_node_module_imports_another_node_module():
    nodes = [p for package in ("qpicar_ros", "sim_bridge") for p in python_files(package) if p.stem.endswith("_node")]
    assert len(nodes) == 6  # sim, discretiser, recovery, agent, hardware, recorder
    for path in nodes:
        others = [m for m in imported_modules(path) if m.rpartition(".")[2].endswith("_node")]
        assert not others, f"{path.name} imports {others}: shared wiring belongs in qpicar_ros/ros/ros_wiring.py"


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
