"""Start a graph as one process per node, like `ros2 launch`, and never leave one behind.

    with launch_graph("sim", overrides={"agent": {"seed": 3}}, env=ros_env.isolated_env()) as g:
        g.wait(timeout=60)          # True once every node has ended
    # leaving the block (or g.stop()) ends every node: SIGINT, then SIGTERM, then SIGKILL

Each node runs with the command `ros2 run qpicar_ros <executable>` would use
(the installed console script), `--ros-args --params-file <generated yaml>`
and the namespace remap. The generated file holds the node's merged
parameters (graphs.node_parameters) keyed by its fully qualified name, so a
namespace never detaches a node from its configuration. When one node exits
on its own, the rest are stopped (a graph with a dead node is not a graph).
Children get SIGTERM if the supervising process dies (Linux PDEATHSIG), so a
killed supervisor leaves no orphans: call launch_graph from a thread that
lives as long as the graph (the main thread, normally).
"""
import ctypes
import functools
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import yaml

from qpicar_ros.core import graphs

_PR_SET_PDEATHSIG = 1


class UnknownExecutable(ValueError):
    pass


def executables() -> dict[str, str]:
    """Executable name -> 'module:function', as setup.py's console_scripts (what `ros2 run` lists)."""
    try:
        eps = metadata.distribution(graphs.PACKAGE).entry_points
    except metadata.PackageNotFoundError:  # no Python metadata: what the install space holds
        lib = _ament_lib_dir()
        return {p.name: "" for p in lib.iterdir()} if lib else {}
    return {ep.name: ep.value for ep in eps if ep.group == "console_scripts"}


def executable_command(executable: str) -> list[str]:
    """The argv that starts `executable`: its installed script, found the way `ros2 run` would.

    An absolute path (a node outside the package, e.g. in tests) is run as is (with this Python for .py).
    """
    if os.path.isabs(executable):
        return [sys.executable, executable] if executable.endswith(".py") else [executable]
    known = executables()
    if executable not in known:
        raise UnknownExecutable(
            f"no executable {executable!r} in package {graphs.PACKAGE}; available: {', '.join(sorted(known))}"
        )
    entry_point = known[executable]
    for path in _script_candidates(executable, entry_point):
        if path.is_file() and os.access(path, os.X_OK):
            return [str(path)]
    # Not installed as a script (e.g. running from a bare source tree): call the entry point.
    module, _, func = entry_point.partition(":")
    return [sys.executable, "-c", f"import sys; from {module} import {func}; sys.exit({func}())"]


def _script_candidates(executable: str, entry_point: str):
    if lib := _ament_lib_dir():  # ros2 run's way: <package prefix>/lib/<package>/<executable>
        yield lib / executable
    # pip route: the console script beside this Python, if it is ours (`sim` is a common name).
    beside = Path(sys.executable).parent / executable
    module = entry_point.partition(":")[0]
    try:
        if module and f"from {module} import" in beside.read_text(errors="replace")[:2000]:
            yield beside
    except OSError:
        pass
    yield Path(sys.prefix) / "lib" / graphs.PACKAGE / executable


def _ament_lib_dir() -> Path | None:
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError:
        return None
    try:
        lib = Path(get_package_prefix(graphs.PACKAGE)) / "lib" / graphs.PACKAGE
    except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset (pip route)
        return None
    return lib if lib.is_dir() else None


def normalise_namespace(namespace: str) -> str:
    namespace = namespace.strip().strip("/")
    return "/" + namespace if namespace else ""


def node_command(spec: graphs.NodeSpec, params_file: str | os.PathLike, namespace: str = "") -> list[str]:
    """`<script> --ros-args -r __node:=NAME --params-file FILE [-r __ns:=NS]` for one node."""
    cmd = [*executable_command(spec.executable), "--ros-args", "-r", f"__node:={spec.name}"]
    cmd += ["--params-file", str(params_file)]
    if namespace:
        cmd += ["-r", f"__ns:={namespace}"]
    return cmd


def params_yaml(spec: graphs.NodeSpec, parameters: dict, namespace: str = "") -> str:
    """A --params-file keyed by the node's fully qualified name, so it applies under any namespace."""
    return yaml.safe_dump({f"{namespace}/{spec.name}": {"ros__parameters": parameters}}, sort_keys=False)


@dataclass
class NodeProcess:
    name: str
    command: list[str]
    popen: subprocess.Popen

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()


class GraphProcesses:
    """The running processes of one graph; see the module docstring."""

    def __init__(self, output, log_prefix: bool, workdir: Path):
        self.processes: list[NodeProcess] = []
        self.first_exit: NodeProcess | None = None  # the node whose own exit stopped the graph
        self._output = output
        self._log_prefix = log_prefix
        self._workdir = workdir
        self._stopping = threading.Event()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []
        self._watcher = threading.Thread(target=self._watch, name="qpicar-launch-watch", daemon=True)

    # -- queries --------------------------------------------------------
    def alive(self) -> bool:
        """True while every node is running."""
        return bool(self.processes) and all(p.returncode is None for p in self.processes)

    def running(self) -> list[str]:
        return [p.name for p in self.processes if p.returncode is None]

    @property
    def returncodes(self) -> dict[str, int | None]:
        return {p.name: p.returncode for p in self.processes}

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until every node has ended (a node ending on its own stops the rest); True if they have."""
        deadline = None if timeout is None else time.monotonic() + timeout
        for p in self.processes:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                p.popen.wait(remaining)
            except subprocess.TimeoutExpired:
                return False
        self._join_readers()
        return True

    # -- shutdown -------------------------------------------------------
    def stop(self, timeout: float = 10.0) -> dict[str, int | None]:
        """End every node: SIGINT (nodes save and stop the car), SIGTERM after `timeout`, then SIGKILL."""
        self._stopping.set()
        for sig, grace in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            live = [p for p in self.processes if p.returncode is None]
            if not live:
                break
            if sig != signal.SIGINT:
                self._say(f"{', '.join(p.name for p in live)} still running: sending {sig.name}")
            for p in live:
                _signal_group(p, sig)
            deadline = time.monotonic() + grace
            for p in live:
                try:
                    p.popen.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        # Each node ran in a process group of its own: nothing it spawned may outlive it.
        for p in self.processes:
            _signal_group(p, signal.SIGKILL)
        self._join_readers()
        shutil.rmtree(self._workdir, ignore_errors=True)
        return self.returncodes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    # -- internals ------------------------------------------------------
    def _start(self, name: str, command: list[str], env: dict) -> None:
        if self._output is None:
            stdout = subprocess.DEVNULL
        elif self._log_prefix:
            stdout = subprocess.PIPE
        else:
            stdout = self._output
        popen = subprocess.Popen(
            command,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=stdout,
            stderr=subprocess.STDOUT if stdout is not None else None,
            start_new_session=True,  # own process group: Ctrl-C reaches the launcher, which stops nodes in order
            preexec_fn=functools.partial(_child_setup, os.getpid()),
        )
        proc = NodeProcess(name, command, popen)
        self.processes.append(proc)
        self._say(f"process started with pid [{popen.pid}]", name)
        if stdout is subprocess.PIPE:
            t = threading.Thread(target=self._pump, args=(proc,), name=f"qpicar-launch-{name}", daemon=True)
            t.start()
            self._threads.append(t)

    def _pump(self, proc: NodeProcess) -> None:
        for raw in iter(proc.popen.stdout.readline, b""):
            self._say(raw.decode(errors="replace").rstrip("\n"), proc.name)
        proc.popen.stdout.close()

    def _watch(self) -> None:
        while not self._stopping.is_set():
            for p in self.processes:
                if p.returncode is not None:
                    if not self._stopping.is_set():
                        self.first_exit = p
                        self._say(f"process has finished cleanly [pid {p.pid}]" if p.returncode == 0
                                  else f"process has died [pid {p.pid}, exit code {p.returncode}]", p.name)
                        self._say("stopping the graph because a node exited")
                        threading.Thread(target=self.stop, daemon=True).start()
                    return
            time.sleep(0.05)

    def _join_readers(self) -> None:
        for t in self._threads:
            t.join(timeout=5.0)

    def _say(self, text: str, name: str = "launch") -> None:
        if self._output is None:
            return
        with self._lock:
            try:
                self._output.write(f"[{name}] {text}\n" if self._log_prefix or name == "launch" else text + "\n")
                self._output.flush()
            except ValueError:  # output closed by the caller: nothing left to tell
                pass


def launch_graph(
    graph,
    overrides: dict[str, dict] | None = None,
    env: dict | None = None,
    log_prefix: bool = True,
    namespace: str = "",
    output=sys.stdout,
    config_dir: str | os.PathLike | None = None,
) -> GraphProcesses:
    """Start every node of `graph` (a name in graphs.GRAPHS or a sequence of NodeSpec).

    overrides: {node name: {parameter: value}} on top of config and graph parameters.
    env: the children's environment (default: this process's); pass ros_env.isolated_env()
    for a private ROS domain. output: where prefixed node output goes (None: discarded).
    """
    specs = graphs.graph(graph) if isinstance(graph, str) else tuple(graph)
    overrides = overrides or {}
    unknown = set(overrides) - {s.name for s in specs}
    if unknown:
        raise ValueError(f"overrides for nodes not in the graph: {', '.join(sorted(unknown))}")
    namespace = normalise_namespace(namespace)
    child_env = dict(os.environ if env is None else env)
    child_env.setdefault("PYTHONUNBUFFERED", "1")  # prefixed lines in the order they happen
    child_env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "1")
    workdir = Path(tempfile.mkdtemp(prefix="qpicar_launch_"))
    handle = GraphProcesses(output, log_prefix, workdir)
    try:
        commands = []
        for spec in specs:  # resolve everything before starting anything
            params = graphs.node_parameters(spec, overrides.get(spec.name), config_dir)
            params_file = workdir / f"{spec.name}.yaml"
            params_file.write_text(params_yaml(spec, params, namespace))
            commands.append((spec.name, node_command(spec, params_file, namespace)))
        for name, command in commands:
            handle._start(name, command, child_env)
    except BaseException:
        handle.stop(timeout=2.0)
        raise
    handle._watcher.start()
    return handle


def _signal_group(proc: NodeProcess, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _child_setup(launcher_pid: int) -> None:
    # Runs in the child between fork and exec. A launcher started in the background of a shell has
    # SIGINT ignored, which its children would inherit: give them the default, so SIGINT stops them.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    # Ask Linux to SIGTERM the child when the launcher dies (the node then stops cleanly, and
    # node_runner's shutdown deadline ends it even if DDS teardown hangs).
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass
    if os.getppid() != launcher_pid:  # the launcher died before the request took effect: no node to run
        os._exit(1)


def restore_sigint() -> None:
    """Make Ctrl-C reach this process even if it was started with SIGINT ignored (`cmd &` in a script).

    Python installs its KeyboardInterrupt handler only when SIGINT is not ignored at start-up, so a
    launcher started in the background of a script would ignore SIGINT and never stop its graph.
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
