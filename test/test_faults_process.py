"""Fault injection with real processes: start-up refusals, signals, shutdown, the launcher (issue 13).

The principles: msg_notes/faults.md.

The nodes run as `ros2 run` starts them (their console scripts); test/fault_nodes.py injects what cannot
be provoked from outside (a take failing at shutdown, a destroy that hangs, a crash log that cannot be
written).
"""
import math
import os
import signal
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import pytest
from cli_helpers import alive, wait_gone

from qpicar_ros.cli.commands import launch as launch_command
from qpicar_ros.core import graphs
from qpicar_ros.learning import checkpoint
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.ros import launcher
from qpicar_ros.ros.liveliness import LIVE_CLOCK_PAUSE
from qpicar_ros.ros.node_runner import SHUTDOWN_DEADLINE

FAULT_NODE = str(Path(__file__).resolve().parent / "fault_nodes.py")


def node_env(tmp_path) -> dict:
    return dict(os.environ, QPICAR_DATA_DIR=str(tmp_path / "data"), PYTHONUNBUFFERED="1")


def run_node(executable: str, params: dict, tmp_path, timeout: float = 60.0) -> subprocess.CompletedProcess:
    args = [a for k, v in params.items() for a in ("-p", f"{k}:={v}")]
    return subprocess.run([*launcher.executable_command(executable), "--ros-args", *args], env=node_env(tmp_path),
                          capture_output=True, text=True, timeout=timeout)


def assert_one_line_refusal(out: subprocess.CompletedProcess, *names: str) -> str:
    text = out.stdout + out.stderr
    assert out.returncode == 1, text
    assert "Traceback" not in text, text
    lines = [line for line in text.splitlines() if "refusing to start" in line]
    assert len(lines) == 1, text
    for name in names:
        assert name in lines[0], lines[0]
    return lines[0]


# --- 16: start-up refusals: one line naming the file or parameter ----------------------------------------------
def test_a_binary_crash_log_is_one_line(tmp_path):
    log = tmp_path / "crash_log.csv"
    log.write_bytes(bytes(range(256)) * 4)
    assert_one_line_refusal(run_node("recovery", {"crash_log": log}, tmp_path), str(log))
    assert log.read_bytes() == bytes(range(256)) * 4


def test_a_directory_instead_of_the_crash_log_is_one_line(tmp_path):
    log = tmp_path / "crash_log.csv"
    log.mkdir()
    assert_one_line_refusal(run_node("recovery", {"crash_log": log}, tmp_path), str(log), "directory")


@pytest.fixture
def read_only_dir(tmp_path):
    """A directory nobody can write to: a read-only tmpfs for root (chmod does not stop root), else mode 0555."""
    path = tmp_path / "ro"
    path.mkdir()
    if os.geteuid() != 0:
        path.chmod(0o555)
        yield path
        path.chmod(0o755)
        return
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(path)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], check=False)


def test_a_read_only_directory_for_a_new_crash_log_is_one_line(tmp_path, read_only_dir):
    log = read_only_dir / "crash_log.csv"
    line = assert_one_line_refusal(run_node("recovery", {"crash_log": log}, tmp_path), str(log))
    assert "Read-only" in line or "Permission denied" in line
    # issue 22: it read "[Errno 30] crash log …: 0 row(s) not written, kept in memory and retried (…)"
    assert "row(s)" not in line and "[Errno" not in line and "crash_log:=" in line, line


def test_a_read_only_data_dir_is_one_line_from_recovery_and_a_learning_agent(tmp_path, read_only_dir):
    env = dict(node_env(tmp_path), QPICAR_DATA_DIR=str(read_only_dir))
    for exe, file in (("recovery", "crash_log.csv"), ("agent", "agent_qlearning.npz")):
        out = subprocess.run(launcher.executable_command(exe), env=env, capture_output=True, text=True, timeout=60)
        line = assert_one_line_refusal(out, f"{read_only_dir / file}: ", "QPICAR_DATA_DIR")
        assert "Read-only" in line or "Permission denied" in line
        assert "row(s)" not in line and "[Errno" not in line, line
    # Before, the agent started, failed every autosave and lost what it learned at the exit.


def test_a_dqn_checkpoint_without_its_optimizer_is_one_line_naming_the_field(tmp_path):
    path = tmp_path / "noopt.pt"
    AgentCore(AgentConfig(algorithm="dqn")).save(path)
    meta, data = checkpoint._read(path)
    del data["optimizer"]
    checkpoint.save(path, "dqn", meta, data, overwrite=True)
    line = assert_one_line_refusal(run_node("agent", {"checkpoint": path, "algorithm": "dqn"}, tmp_path), str(path))
    assert "field 'optimizer' is missing" in line, line  # was "unusable checkpoint contents ('optimizer')"


def test_a_corrupt_checkpoint_is_one_line_naming_file_and_field(tmp_path):
    path = tmp_path / "agent_qlearning.npz"
    AgentCore(AgentConfig()).save(path)
    meta, data = checkpoint._read(path)
    data["q"][0, 0] = math.nan
    checkpoint.save(path, "qtable", meta, data, overwrite=True)
    before = path.read_bytes()
    assert_one_line_refusal(run_node("agent", {"checkpoint": path}, tmp_path), str(path), "'q'")
    assert path.read_bytes() == before


def test_bad_graph_parameters_are_one_line_naming_the_parameter(tmp_path):
    out = run_node("hardware", {"use_fake_devices": "true", "motor_pwm_channels": "[4,99]"}, tmp_path)
    assert_one_line_refusal(out, "motor_pwm_channels", "99")
    out = run_node("sim", {"circle_obstacles": "[0.5,0.5,-0.1]"}, tmp_path)
    assert_one_line_refusal(out, "circle_obstacles[2]")
    out = run_node("sim", {"circle_obstacles": "[0.5,.nan,0.1]"}, tmp_path)  # was "...: expected list"
    assert_one_line_refusal(out, "circle_obstacles[1] = nan: not a number (NaN)")


def test_motor_pwm_channels_without_the_hardware_libraries_is_one_line(tmp_path):
    # issue 22: "motor_pwm_channels:=[4,99] dies with a traceback when gpiozero is missing"
    blocker = tmp_path / "blocked"
    for name in ("octasonic", "spidev", "smbus2", "gpiozero"):
        (blocker / name).mkdir(parents=True)
        (blocker / name / "__init__.py").write_text(f"raise ModuleNotFoundError('No module named {name}')\n")
    env = dict(node_env(tmp_path), PYTHONPATH=f"{blocker}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    for fake, names in (("true", ("motor_pwm_channels", "99")), ("false", ("use_fake_devices:=true", "library"))):
        out = subprocess.run([*launcher.executable_command("hardware"), "--ros-args", "-p",
                              f"use_fake_devices:={fake}", "-p", "motor_pwm_channels:=[4,99]"], env=env,
                             capture_output=True, text=True, timeout=60)
        assert_one_line_refusal(out, *names)


def test_a_folder_given_as_checkpoint_is_one_line_saying_so(tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    out = run_node("agent", {"checkpoint": str(folder)}, tmp_path)  # was "...: no such checkpoint file"
    assert_one_line_refusal(out, f"{folder}: a folder, not a checkpoint file", f"{folder}/agent_qlearning.npz")
    assert list(folder.iterdir()) == [] and not (tmp_path / "runs.lock").exists()  # nothing made beside it


# --- 21: Ctrl-C before the node is up ----------------------------------------------------------------------------
@pytest.mark.parametrize("delay", [0.3, 1.2])
def test_sigint_while_the_agent_starts_prints_no_traceback(tmp_path, delay):
    proc = subprocess.Popen([*launcher.executable_command("agent"), "--ros-args", "-p", "algorithm:=dqn"],
                            env=node_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(delay)  # inside the imports (torch alone takes seconds)
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=30)
    finally:
        proc.kill()  # one that ran on must not stay in the domain the next tests claim (and fail on)
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    assert proc.returncode in (0, -signal.SIGINT), out  # -2: before Python installed its handler


# --- 14: the take that fails while the context shuts down ------------------------------------------------------
def test_a_take_error_during_shutdown_is_a_clean_stop_but_not_while_running(tmp_path):
    out = subprocess.run([sys.executable, FAULT_NODE, "--ros-args", "-p", "take_error_at_shutdown:=true"],
                         env=node_env(tmp_path), capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    out = subprocess.run([sys.executable, FAULT_NODE, "--ros-args", "-p", "take_error_while_up:=true"],
                         env=node_env(tmp_path), capture_output=True, text=True, timeout=30)
    assert out.returncode == 1 and "RuntimeError: Unable to convert" in out.stderr  # a real error stays loud


# --- issue 22: Ctrl-C in a ros2 launch terminal reaches a node twice: the second must not cut its save short ----
def test_a_second_sigint_while_a_node_saves_lets_the_save_finish(tmp_path):
    saved = tmp_path / "saved.txt"
    proc = subprocess.Popen([sys.executable, FAULT_NODE, "--ros-args", "-p", f"slow_save:={saved}"],
                            env=node_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    try:
        for expected, then in (("spinning", signal.SIGINT), ("saving", signal.SIGINT)):
            for line in proc.stdout:
                lines.append(line)
                if expected in line:
                    break
            proc.send_signal(then)  # the second lands inside the 1-s save
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines) + out
    assert proc.returncode == 0, text
    assert "KeyboardInterrupt" not in text and "Traceback" not in text, text
    assert saved.read_text() == "complete", text


# --- 9: a file not saved at the end fails the exit code, and the launch ----------------------------------------
def test_unwritten_crash_log_rows_make_the_node_exit_1_naming_the_file(tmp_path):
    log = tmp_path / "crash_log.csv"
    out = subprocess.run([sys.executable, FAULT_NODE, "--ros-args", "-p", f"unwritable_crash_log:={log}",
                          "-p", "exit_after:=0.5"], env=node_env(tmp_path), capture_output=True, text=True, timeout=30)
    assert out.returncode == 1, out.stderr
    lines = [line for line in out.stderr.splitlines() if str(log) in line and "not written" in line]
    assert lines and "Traceback" not in out.stderr, out.stderr


def test_a_launch_whose_node_could_not_save_exits_1(tmp_path, monkeypatch, capsys):
    log = tmp_path / "crash_log.csv"
    specs = (graphs.NodeSpec(FAULT_NODE, "faulty", None, {"unwritable_crash_log": str(log), "exit_after": 1.0}),
             graphs.NodeSpec(FAULT_NODE, "other", None, {}))
    monkeypatch.setitem(graphs.GRAPHS, "faults", specs)
    monkeypatch.setenv("QPICAR_DATA_DIR", str(tmp_path / "data"))
    args = types.SimpleNamespace(graph="faults", assignments=[], dry_run=False, no_prefix=False, stop_timeout=5.0)
    assert launch_command.run(args) == 1
    assert "faulty exit 1" in capsys.readouterr().err


# --- 12 and 15: nothing outlives a killed launcher, even a node whose teardown hangs ----------------------------
SUPERVISOR = """
import sys, time
from qpicar_ros.core import graphs
from qpicar_ros.ros import launcher
specs = (graphs.NodeSpec(sys.argv[1], "faulty", None, {"hang_on_destroy": True}),
         graphs.NodeSpec(sys.argv[1], "other", None, {}))
g = launcher.launch_graph(specs, output=None)
print(" ".join(str(p.pid) for p in g.processes), flush=True)
time.sleep(600)
"""


def test_kill_9_of_the_launcher_leaves_no_orphan_even_with_a_hung_teardown(tmp_path):
    sup = subprocess.Popen([sys.executable, "-c", SUPERVISOR, FAULT_NODE], env=node_env(tmp_path),
                           stdout=subprocess.PIPE, text=True)
    pids = [int(p) for p in sup.stdout.readline().split()]
    assert len(pids) == 2 and all(alive(p) for p in pids)
    time.sleep(2.0)  # let both nodes come up (the hang is in destroy_node, after spinning)
    sup.kill()
    sup.wait()
    t0 = time.monotonic()
    left = wait_gone(pids, timeout=SHUTDOWN_DEADLINE + 5.0)
    for pid in left:  # do not leave them behind if the test fails
        os.kill(pid, signal.SIGKILL)
    assert not left, f"orphans after kill -9 of the launcher: {left}"
    assert time.monotonic() - t0 <= SHUTDOWN_DEADLINE + 5.0


# --- 14: a SIGTERM as rclpy.spin starts (seen in CI): the shutdown takes the global executor, a clean exit 0 --------
SPIN_RACE = """
import rclpy
from rclpy.node import Node
from qpicar_ros.ros.node_runner import spin

class Quitter(Node):
    def __init__(self):
        super().__init__("quitter")
        rclpy.shutdown()  # what the SIGTERM handler does ...
        rclpy.get_global_executor = lambda: None  # ... just as rclpy.spin fetches its executor

spin(Quitter)
"""


def test_a_shutdown_as_spin_starts_is_a_clean_exit(tmp_path):
    proc = subprocess.run([sys.executable, "-c", SPIN_RACE], env=node_env(tmp_path), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr


# --- 13 and the acceptance: a launcher started with SIGINT ignored stops the sim graph cleanly within 3 s --------
def test_qpicar_launch_with_sigint_ignored_stops_every_node_with_0_within_3_s(tmp_path):
    data = tmp_path / "data"
    cmd = [*launcher.executable_command("qpicar"), "launch", "sim", "agent.algorithm:=dqn",
           f"agent.checkpoint:={data}/agent.pt", f"recovery.crash_log:={data}/crash_log.csv"]
    proc = subprocess.Popen(cmd, env=node_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))  # as `cmd &` in a script
    lines, up = [], threading.Event()

    def read():
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("[agent]") and "episode 1:" in line:  # steps taken: there is something to save
                up.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert up.wait(90), "".join(lines)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
        elapsed = time.monotonic() - t0
        load = os.getloadavg()[0] / (os.cpu_count() or 1)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(5)
    text = "".join(lines)
    assert proc.returncode == 0, text
    assert "Traceback" not in text and "sending SIGTERM" not in text, text
    # 3 s on a machine with a core to spare (issue 13); two cores shared by four test runs stretch every stop in
    # proportion (5.67 s seen at load 9.8). A stop that hangs fails regardless: node_runner's SHUTDOWN_DEADLINE
    # ends a node with SIGALRM (exit -14, so the launch exits 1) and the launcher escalates ("sending SIGTERM").
    limit = 3.0 * max(1.0, load)
    assert elapsed < limit, f"{elapsed:.2f} s from SIGINT to the launcher's exit (load {load:.1f} per core)\n{text}"
    assert (data / "agent.pt").is_file()  # the agent saved on the way out


# --- 10: two graphs (two ROS domains) on one default data directory ------------------------------------------
def test_a_second_graph_on_the_default_data_dir_refuses_in_one_line_naming_file_and_holder(tmp_path):
    env = node_env(tmp_path)
    first = subprocess.Popen([*launcher.executable_command("recovery")], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    lock = tmp_path / "data" / "crash_log.csv.lock"
    try:
        t0 = time.monotonic()
        while not (lock.is_file() and f"pid {first.pid}" in lock.read_text()):
            assert first.poll() is None and time.monotonic() - t0 < 60, "the first recovery node did not come up"
            time.sleep(0.1)
        rows_before = (tmp_path / "data" / "crash_log.csv").read_bytes()
        other_domain = dict(env, ROS_DOMAIN_ID=str((int(env.get("ROS_DOMAIN_ID", "0")) + 1) % 100))
        second = subprocess.run([*launcher.executable_command("recovery")], env=other_domain, capture_output=True,
                                text=True, timeout=60)
        line = assert_one_line_refusal(second, str(tmp_path / "data" / "crash_log.csv"), f"recovery pid {first.pid}",
                                       "in use by another graph")
        assert "ROS_DOMAIN_ID" in line
        assert (tmp_path / "data" / "crash_log.csv").read_bytes() == rows_before  # the owner's log is untouched
    finally:
        first.send_signal(signal.SIGINT)
        first.wait(timeout=20)
    assert first.returncode == 0


# --- the sim graph's nodes as separate processes, without the launcher (kill -9 of one of them) -------------------
class Graph:
    """The sim graph's four nodes started one by one (as ros2 launch would, without it), and a watcher node that
    records recovery/active, cmd_vel and /diagnostics with the wall time (time.monotonic) each arrived."""

    def __init__(self, tmp_path, overrides):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped
        from std_msgs.msg import Bool

        from qpicar_ros.ros.ros_wiring import LATCHED

        self.tmp_path, self.procs = tmp_path, {}
        for spec in graphs.graph("sim"):
            params_file = tmp_path / f"{spec.name}.yaml"
            params_file.write_text(launcher.params_yaml(spec, graphs.node_parameters(spec, overrides.get(spec.name))))
            self.procs[spec.name] = subprocess.Popen(
                launcher.node_command(spec, params_file), env=node_env(tmp_path),
                stdout=open(tmp_path / f"{spec.name}.log", "w"), stderr=subprocess.STDOUT)
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.watcher = rclpy.create_node("watcher", context=self.context)
        self.active, self.cmds, self.statuses = [], [], []
        self.watcher.create_subscription(Bool, "recovery/active", lambda m: self.active.append(m.data), LATCHED)
        self.watcher.create_subscription(TwistStamped, "cmd_vel", lambda m: self.cmds.append((time.monotonic(),
                                                                                               m.twist)), 10)
        self.watcher.create_subscription(DiagnosticArray, "/diagnostics", lambda a: self.statuses.extend(
            (time.monotonic(), s) for s in a.status), 50)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.watcher)

    def spin_until(self, predicate, timeout):
        end = time.monotonic() + timeout
        while not predicate() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def kill(self, name: str) -> float:
        """kill -9 of node `name`; the wall time (time.monotonic) of its end."""
        self.procs[name].kill()
        self.procs[name].wait()
        return time.monotonic()

    def first(self, text: str, since: float = 0.0):
        """(wall time, status) of the first /diagnostics status whose message holds `text`, received after `since`."""
        return next(((t, s) for t, s in self.statuses if t > since and text in s.message), None)

    def stops_after(self, since: float) -> list:
        return [tw for t, tw in self.cmds if t > since]

    def stop(self) -> dict:
        """SIGINT to every node still running; {name: exit code}, and the watcher shut down."""
        import rclpy

        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        codes = {}
        for name, p in self.procs.items():
            try:
                codes[name] = p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                codes[name] = "killed"
        self.executor.shutdown()
        self.watcher.destroy_node()
        rclpy.shutdown(context=self.context)
        return codes

    def logs(self) -> dict:
        return {name: (self.tmp_path / f"{name}.log").read_text()[-3000:] for name in self.procs}


def is_stop(twist) -> bool:
    return twist.linear.x == 0.0 and twist.angular.z == 0.0


# The detection takes the liveliness lease (0.2 s; measured 0.18-0.19 s after the kill, within one control period);
# the bound allows what scheduling adds on a busy machine (two cores shared by four test runs: 0.99 s seen once),
# and stays below what any older sign could do (recovery_timeout 8 s of sensor time: 2 wall s at 4x). A killed
# sim takes LIVE_CLOCK_PAUSE more: /clock silent beyond a live lockstep sim's longest pause (0.68-0.84 s at load 7).
DETECTION_S = 1.0


def detection_bound() -> float:
    """DETECTION_S, stretched by the load per core beyond one: at load 18 on two cores a node got so little CPU
    that 'recovery silent' came 2.12 s after the kill, by recovery_timeout, the liveliness loss unread behind it.
    So the tests also check that the liveliness sign itself fired (its counter, or its message)."""
    return DETECTION_S * max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


# --- 4 and issue 22: the recovery process killed (kill -9) mid-recovery, nodes run without the launcher ---------
def test_kill_9_of_recovery_mid_recovery_stops_the_car_and_the_agent_says_so(tmp_path):
    from diagnostic_msgs.msg import DiagnosticStatus

    from qpicar_ros.core.crashlog import read_crash_log

    log = tmp_path / "crash_log.csv"
    # Realtime at 4x: a recovery (3.5 s) lasts about 0.9 wall s, time enough to kill it in the middle; the
    # agent's recovery_timeout (8 s, its default) is 2 wall s: only the liveliness can be as quick as DETECTION_S.
    overrides = {"sim": {"mode": "realtime", "real_time_factor": 4.0},
                 "agent": {"checkpoint": str(tmp_path / "agent.npz")},
                 "recovery": {"crash_log": str(log)}}
    g = Graph(tmp_path, overrides)
    try:
        # A recovery the agent sees begin: a crash at the start pose can come before the agent is up.
        assert g.spin_until(lambda: g.first("learning") is not None, 90), "the agent did not come up"
        seen = len(g.active)
        assert g.spin_until(lambda: True in g.active[seen:], 90), "no recovery started"
        g.procs["recovery"].send_signal(signal.SIGSTOP)  # mid-recovery (its 1 s pause has just begun) ...
        killed = g.kill("recovery")  # ... and gone, as kill -9
        bound = detection_bound()
        rows = read_crash_log(log)
        assert g.spin_until(lambda: g.first("recovery silent", killed), 40), \
            "the agent never reported 'recovery silent'"
        t_silent, status = g.first("recovery silent", killed)
        assert status.level == DiagnosticStatus.ERROR
        # Issue 22: noticed within a control period of wall time (the liveliness lease, 0.2 s), not after the
        # DDS lease (20 s) or recovery_timeout of sensor time; before, it was OK for 17.5 s and drove 0.43 m.
        assert t_silent - killed < bound, f"'recovery silent' {t_silent - killed:.2f} s after: {status.message}"
        assert g.spin_until(lambda: any(  # the liveliness sign fired, whichever sign was first
            st.name == "agent: learning" and any(kv.key == "recovery_liveliness_losses" and kv.value != "0"
                                                 for kv in st.values) for t, st in g.statuses if t > killed), 10)
        assert g.spin_until(lambda: len(g.stops_after(t_silent)) >= 3, 5)
        assert all(is_stop(tw) for tw in g.stops_after(t_silent))  # nothing but stops
        print(f"kill -9 of recovery: 'recovery silent' ({status.message}) on /diagnostics after "
              f"{t_silent - killed:.2f} s, {len(g.stops_after(t_silent))} zero commands since, crash rows "
              f"{len(rows)} before / {len(read_crash_log(log))} after")
        assert read_crash_log(log) == rows  # no row lost or changed
        assert all(p.poll() is None for name, p in g.procs.items() if name != "recovery")  # no node died
    finally:
        codes = g.stop()
    assert {n: c for n, c in codes.items() if n != "recovery"} == {"sim": 0, "discretiser": 0, "agent": 0}, (
        codes, g.logs())


# --- issue 22: the sim killed (kill -9) under use_sim_time: /clock stops, and the wall clock notices ------------
def test_kill_9_of_the_lockstep_sim_stops_the_car_and_discretiser_and_agent_say_so(tmp_path):
    from diagnostic_msgs.msg import DiagnosticStatus

    # The training graph as `qpicar launch sim` runs it (lockstep, every node but the sim on /clock): it trains
    # at full speed first, so a false "stopped" from a lockstep pause (the agent learning, a slow tick) shows.
    overrides = {"agent": {"checkpoint": str(tmp_path / "agent.npz")},
                 "recovery": {"crash_log": str(tmp_path / "crash_log.csv")}}
    g = Graph(tmp_path, overrides)
    try:
        assert g.spin_until(lambda: len(g.cmds) > 400, 90), "the graph did not train"
        g.spin_until(lambda: False, 3.0)  # 3 s more of training at full speed
        assert g.first("stopped") is None, g.first("stopped")  # no false alarm while it trains
        killed = g.kill("sim")
        bound, noticed = detection_bound() + LIVE_CLOCK_PAUSE, killed
        for node in ("discretiser", "agent"):
            assert g.spin_until(lambda n=node: any(t > killed and st.name.startswith(n) and "/clock stopped" in
                                                   st.message for t, st in g.statuses), 10), \
                f"{node} never reported '/clock stopped'"
            t_stopped, status = next((t, st) for t, st in g.statuses
                                     if t > killed and st.name.startswith(node) and "/clock stopped" in st.message)
            assert status.level == DiagnosticStatus.ERROR, status
            assert t_stopped - killed < bound, f"{node}: '/clock stopped' {t_stopped - killed:.2f} s after"
            # The liveliness sign itself fired, not only clock_timeout (2 s): on a loaded machine clock_timeout can
            # come first (seen at load 6: the loss event read late), then the next status says why.
            assert g.spin_until(lambda n=node: any(t > killed and st.name.startswith(n) and "is gone" in st.message
                                                   for t, st in g.statuses), 5), (node, status.message)
            noticed = max(noticed, t_stopped)
            print(f"kill -9 of the sim: {node} '{status.message}' {t_stopped - killed:.2f} s after the kill")
        assert g.spin_until(lambda: len(g.stops_after(noticed)) >= 3, 5)
        assert all(is_stop(tw) for tw in g.stops_after(noticed))  # the car is stopped by both
        assert all(p.poll() is None for name, p in g.procs.items() if name != "sim")  # no node died
    finally:
        codes = g.stop()
    assert {n: c for n, c in codes.items() if n != "sim"} == {"discretiser": 0, "recovery": 0, "agent": 0}, (
        codes, g.logs())


# --- issue 22: a second graph in the same ROS domain refuses at start; the first keeps running ------------------
def test_a_second_sim_graph_in_the_same_domain_refuses_at_start_and_the_first_keeps_training(tmp_path):
    first = tmp_path / "first"
    first.mkdir()
    g = Graph(first, {"agent": {"checkpoint": str(first / "agent.npz")},
                      "recovery": {"crash_log": str(first / "crash_log.csv")}})
    try:
        assert g.spin_until(lambda: len(g.cmds) > 100, 90), "the first graph did not train"
        second = tmp_path / "second"
        out = subprocess.run([*launcher.executable_command("qpicar"), "launch", "sim",
                              f"agent.checkpoint:={second}/agent.npz", f"recovery.crash_log:={second}/crash_log.csv"],
                             env=node_env(tmp_path), capture_output=True, text=True, timeout=90)
        text = out.stdout + out.stderr
        assert out.returncode != 0, text
        lines = [line for line in text.splitlines() if "refusing to start" in line]
        assert len(lines) == 1 and "[sim]" in lines[0], text
        # Known from the first sim's domain lock, not from discovery (which missed it in CI: the launch ran on)
        assert f"another graph's sim runs in ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')} on this machine " \
               f"(sim pid {g.procs['sim'].pid}" in lines[0] and "Traceback" not in text, text
        print(lines[0])
        assert all(p.poll() is None for p in g.procs.values()), g.logs()  # the first graph is still up ...
        cmds = len(g.cmds)
        assert g.spin_until(lambda: len(g.cmds) > cmds + 100, 30)  # ... and trains on
    finally:
        codes = g.stop()
    assert codes == {"sim": 0, "discretiser": 0, "recovery": 0, "agent": 0}, (codes, g.logs())


SIM_LOCK_HOLDER = """
import sys, time
import rclpy
from sim_bridge.sim_node import SimNode
rclpy.init()
SimNode.check_start()
print("held", flush=True)
time.sleep(120)
"""


def test_the_sim_domain_lock_refuses_a_second_sim_at_once_and_is_freed_by_kill_9(tmp_path):
    from qpicar_ros.core.file_lock import FileLock
    from qpicar_ros.ros.ros_env import isolated_env
    from sim_bridge.sim_node import domain_lock_path
    env = isolated_env(node_env(tmp_path))  # a domain of its own
    holder = subprocess.Popen([sys.executable, "-c", SIM_LOCK_HOLDER], env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        out = subprocess.run([*launcher.executable_command("sim")], env=env, capture_output=True, text=True,
                             timeout=60)
        line = assert_one_line_refusal(out, f"ROS_DOMAIN_ID {env['ROS_DOMAIN_ID']} on this machine",
                                       f"sim pid {holder.pid}")
        assert "[sim]" in line
    finally:
        holder.kill()  # kill -9: no handler runs, only the kernel releases the lock
        holder.wait(timeout=20)
    FileLock(domain_lock_path(env["ROS_DOMAIN_ID"]), "sim").release()  # free: a restart is not blocked
