"""A colcon workspace of this package outside the checkout, and the environment `source install/setup.bash` gives.

Used by test_colcon.py (the install layout) and test_ros2_tools.py (the real ros2 tools), through conftest's
session fixture `colcon_install`, so one build serves both.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SOURCES = ("package.xml", "setup.py", "setup.cfg", "resource", "config", "launch", "qpicar_ros", "sim_bridge")


def build(ws: Path) -> Path:
    """`colcon build` a copy of the package in `ws` (no build/ install/ log/ in the checkout); the install prefix."""
    src = ws / "src" / "qpicar_ros"
    src.mkdir(parents=True)
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(REPO / name, src / name)
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent)) or "colcon"
    result = subprocess.run(
        [colcon, "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
         "--build-base", str(ws / "build"), "--install-base", str(ws / "install")],
        cwd=ws, capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return ws / "install" / "qpicar_ros"


def sourced_env(prefix: Path) -> dict:
    """What `source install/setup.bash` does for this package: the ament index and its Python path."""
    site = next(prefix.glob("lib/python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix))
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")]))
    return env
