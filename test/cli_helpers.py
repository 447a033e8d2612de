"""Helpers shared by the CLI tests: receiving from a node in another process, checking processes are gone,
running a discovering command until what it reports is there, watching a process's output, and a `qpicar launch` run
as a user runs it."""
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time

from rclpy.node import Node


def receive_one(executor, spin_until, msg_type, topic: str, timeout: float = 20.0):
    """The first `msg_type` message on `topic`, received by a probe node on the test executor."""
    node = Node("probe", context=executor.context)
    executor.add_node(node)
    got = []
    node.create_subscription(msg_type, topic, got.append, 10)
    assert spin_until(lambda: got, timeout=timeout), f"nothing on {topic} within {timeout} s"
    return got[0]


def receive_one_in(env: dict, msg_type, topic: str, timeout: float = 20.0, proc=None):
    """receive_one, in the ROS domain of `env` (ros_env.isolated_env: a domain of the test's own, where no other
    test's sim ticks /clock, so a sim started there does not refuse as a second graph); stops early if `proc`
    exits."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        executor = SingleThreadedExecutor(context=context)
        probe = Node("probe", context=context)
        executor.add_node(probe)
        got = []
        probe.create_subscription(msg_type, topic, got.append, 10)
        deadline = time.monotonic() + timeout
        while not got and time.monotonic() < deadline and (proc is None or proc.poll() is None):
            executor.spin_once(timeout_sec=0.1)
        assert got, f"nothing on {topic} within {timeout} s"
        return got[0]
    finally:
        rclpy.try_shutdown(context=context)


def alive(pid: int) -> bool:
    """True while `pid` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def wait_gone(pids, timeout: float = 10.0) -> list[int]:
    """Wait until none of `pids` is alive; returns the ones still alive."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and any(alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def until_discovered(attempt, done, timeout: float = 30.0, first_wait: float = 0.5):
    """attempt(wait) -> result, with a discovery wait of 0.5, 1, 2, ... s, until done(result) or `timeout` s pass.

    A command's fresh node needs its own discovery time, which no fixed wait bounds on a loaded machine;
    the last result is returned for the test to assert on.
    """
    deadline = time.monotonic() + timeout
    wait = first_wait
    while True:
        result = attempt(wait)
        if done(result) or time.monotonic() + wait >= deadline:
            return result
        wait *= 2


class Watched:
    """A process whose output (stdout and stderr) a thread reads line by line, so a test waits on what it says."""

    def __init__(self, cmd, env, **popen):
        self.proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     **popen)
        self.lines: list[str] = []
        self.ended = False
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self.ended = True
            self._changed.notify_all()

    @property
    def text(self) -> str:
        return "".join(self.lines)

    def first(self, text: str) -> str | None:
        """The first line that holds `text`, or None."""
        return next((line for line in self.lines if text in line), None)

    def wait_for(self, text: str, timeout: float) -> bool:
        """True once a line holds `text`; False if the output ended or `timeout` s passed first."""
        with self._changed:
            self._changed.wait_for(lambda: self.first(text) is not None or self.ended, timeout)
            return self.first(text) is not None

    def stop(self, sig=signal.SIGINT, timeout: float = 20.0, group: bool = False) -> int | None:
        """Send `sig` (to the process group with `group`, as a terminal's Ctrl-C does) and wait; kill it after
        `timeout` s. Returns the exit code (None: it had to be killed)."""
        if self.proc.poll() is None:
            if group:
                os.killpg(self.proc.pid, sig)
            else:
                self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL) if group else self.proc.kill()
            self.proc.wait()
            code = None
        self._reader.join(5)
        return code


@contextlib.contextmanager
def qpicar_launch(arguments, env):
    """`qpicar launch ARGUMENTS` as a user runs it; yields (process, its output lines so far). On the way out the
    launch gets SIGINT (Ctrl-C) if still running, and is killed if it has not ended 30 s later."""
    watched = Watched([sys.executable, "-m", "qpicar_ros.cli", "launch", *arguments], env)
    try:
        yield watched.proc, watched.lines
    finally:
        watched.stop(timeout=30.0)
