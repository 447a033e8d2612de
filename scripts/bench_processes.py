"""How long the sim graph's processes take to come up and to go away (msg_notes/faults.md, issue 13: 15, 21).

    .venv/bin/python scripts/bench_processes.py [--algorithm dqn] [--runs 2] [--json FILE [--quick]]

Per run: the graph starts under the project's launcher (qpicar_ros.ros.launcher.launch_graph, as
`qpicar launch sim` does) in a private ROS domain and data directory; "first command" is the
wall time from the launch to the first cmd_vel on the graph (the agent's answer to the first state);
after a few more seconds every node gets SIGINT at once and each one's exit time and code is
recorded. Prints one line per run.
"""
import argparse
import importlib.util
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

if importlib.util.find_spec("qpicar_ros") is None:  # not when a reference arm's tree is on PYTHONPATH
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_record import write_record  # noqa: E402

from qpicar_ros.ros import ros_env  # noqa: E402

# Where a tree keeps its launcher: this one, and the start-up benches' reference trees from before the layout move
# (issue 21), whose arms run one_run on their own tree (on PYTHONPATH).
LAUNCHER_FILES = (Path("qpicar_ros/ros/launcher.py"), Path("qpicar_ros/launcher.py"))


def tree_launcher():
    """The launcher module of the tree whose qpicar_ros is imported (found by its file, so a moved one is too)."""
    tree = Path(importlib.util.find_spec("qpicar_ros").origin).parent.parent
    path = next(p for p in LAUNCHER_FILES if (tree / p).is_file())
    return importlib.import_module(".".join(path.with_suffix("").parts))


class _Signal:
    """A launcher output that only notes that some node has written a line of its own (not the launcher's "process
    started" line about it), i.e. its node exists; the lines themselves are dropped, as with output=None."""

    def __init__(self, event: threading.Event):
        self.event = event

    def write(self, text: str) -> int:
        if "process started with pid" not in text:
            self.event.set()
        return len(text)

    def flush(self) -> None:
        pass


def _stop_all(handle) -> dict:
    """SIGINT to every node at once; {node: (seconds to its exit, exit code)}."""
    stopped = {}
    t_sig = time.monotonic()
    stopper = threading.Thread(target=handle.stop, kwargs={"timeout": 10.0})
    stopper.start()
    while len(stopped) < len(handle.processes):
        for p in handle.processes:
            if p.name not in stopped and p.returncode is not None:
                stopped[p.name] = (time.monotonic() - t_sig, p.returncode)
        time.sleep(0.005)
    stopper.join()
    return stopped


def one_run(algorithm: str, settle: float, extra: dict[str, dict] | None = None) -> dict:
    """One start-up and stop of the sim graph; `extra`: more node parameters ({node: {parameter: value}})."""
    import rclpy
    from geometry_msgs.msg import TwistStamped

    data = tempfile.mkdtemp(prefix="qpicar_bench_")
    env = dict(os.environ, QPICAR_DATA_DIR=data)
    own = {"agent": {"algorithm": algorithm, "checkpoint": f"{data}/agent.ckpt"},
           "recovery": {"crash_log": f"{data}/crash_log.csv"}}
    extra = extra or {}
    overrides = {node: {**extra.get(node, {}), **own.get(node, {})} for node in {**extra, **own}}
    # The measuring node is made once a node of the graph has logged its first line: made before the graph's
    # processes had DDS participants, its own discovered theirs only about 3.6 s after its start here (Fast DDS on
    # loopback), so every first command before then was missed and the start-up read 3.6 s however quick the graph
    # was. The first command's stamp is kept: 0 is the answer to tick 0 itself.
    node_up = threading.Event()
    t0 = time.monotonic()
    handle = tree_launcher().launch_graph("sim", overrides, env=env, output=_Signal(node_up))
    node_up.wait(10.0)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_processes", context=context)
    first = threading.Event()
    stamps = []

    def on_command(msg) -> None:
        if not first.is_set():
            stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
            first.set()

    node.create_subscription(TwistStamped, "cmd_vel", on_command, 10)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    while not first.is_set() and time.monotonic() - t0 < 60 and handle.alive():
        executor.spin_once(timeout_sec=0.01)
    first_command = time.monotonic() - t0 if first.is_set() else float("nan")
    executor.shutdown()
    node.destroy_node()
    context.try_shutdown()
    time.sleep(settle)
    stopped = _stop_all(handle)
    return {"first_command": first_command, "first_stamp": stamps[0] if stamps else float("nan"), "stopped": stopped,
            "saved": Path(f"{data}/agent.ckpt").is_file()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algorithm", default="dqn", choices=("dqn", "qlearning"))
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--settle", type=float, default=3.0, help="seconds of running after the first command")
    parser.add_argument("--json", type=Path, help="also write the numbers, command, date, machine and commit here")
    parser.add_argument("--quick", action="store_true", help="--json: mark the record as a shortened run")
    args = parser.parse_args()
    runs = []
    ros_env.localhost_only()
    os.environ["ROS_DOMAIN_ID"] = str(ros_env.claim_domain_id())
    for i in range(args.runs):
        r = one_run(args.algorithm, args.settle)
        stops = ", ".join(f"{n} {t:.2f} s (exit {c})" for n, (t, c) in r["stopped"].items())
        print(f"run {i + 1} {args.algorithm}: first command {r['first_command']:.2f} s after launch; "
              f"after SIGINT: {stops}; checkpoint saved: {r['saved']}", flush=True)
        runs.append({"first_command_s": r["first_command"], "checkpoint_saved": r["saved"],
                     "stopped": {n: {"exit_s": t, "returncode": c} for n, (t, c) in r["stopped"].items()}})
    write_record(args.json, "processes", {"algorithm": args.algorithm, "settle_s": args.settle, "runs": runs},
                 args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
