"""Helpers shared by the CLI tests: receiving from a node in another process, checking processes are gone,
running a discovering command until what it reports is there, and a `qpicar launch` run as a user runs it."""
import contextlib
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


@contextlib.contextmanager
def qpicar_launch(arguments, env):
    """`qpicar launch ARGUMENTS` as a user runs it; yields (process, its output lines so far). On the way out the
    launch gets SIGINT (Ctrl-C) if still running, and is killed if it has not ended 30 s later."""
    proc = subprocess.Popen([sys.executable, "-m", "qpicar_ros.cli", "launch", *arguments],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)
    reader.start()
    try:
        yield proc, lines
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        reader.join(timeout=5.0)
