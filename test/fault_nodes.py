"""A node that misbehaves on purpose, for test_faults_process.py (run as a script; not collected by pytest).

Parameters:
- take_error_at_shutdown: a timer sends SIGTERM to this process, waits for the context to shut down and
  then raises what rclpy's take raised under real tools ("Unable to convert call argument '0' ...");
- take_error_while_up: raises the same RuntimeError with the context up (a real error: must not be hidden);
- hang_on_destroy: destroy_node spins for ever holding the GIL (as Fast DDS participant destruction did);
- unwritable_crash_log: a crash log whose row cannot be written (its path turns into a directory);
- exit_after: seconds after start-up until the node ends itself with sys.exit(0) (0: never);
- slow_save: a file destroy_node writes after SLOW_SAVE_S of work, printing "saving" first (a save that a
  second Ctrl-C can land in).
"""
import os
import signal
import sys
import time
from pathlib import Path

import rclpy
from rclpy.node import Node

from qpicar_ros.core.crashlog import CrashLogWriter
from qpicar_ros.ros.node_runner import spin

TAKE_ERROR = "Unable to convert call argument '0' to Python object"
SLOW_SAVE_S = 1.0


class FaultNode(Node):
    def __init__(self, **kwargs):
        super().__init__("faulty", **kwargs)
        self.take_at_shutdown = self.declare_parameter("take_error_at_shutdown", False).value
        self.take_while_up = self.declare_parameter("take_error_while_up", False).value
        self.hang = self.declare_parameter("hang_on_destroy", False).value
        self.exit_after = self.declare_parameter("exit_after", 0.0).value
        self.slow_save = self.declare_parameter("slow_save", "").value
        log = self.declare_parameter("unwritable_crash_log", "").value
        if log:
            self.writer = CrashLogWriter(log)
            Path(log).unlink()
            Path(log).mkdir()
            try:
                self.writer.append(0.0, 1.0)
            except OSError as err:
                self.get_logger().error(str(err))
        self.started = time.monotonic()
        self.spinning = False
        self.create_timer(0.05, self.tick)
        self.get_logger().info("faulty node up")

    def tick(self):
        if not self.spinning:  # a signal from now on stops a running node, not one still starting
            self.spinning = True
            print("spinning", flush=True)
        if self.take_while_up:
            raise RuntimeError(TAKE_ERROR)
        if self.take_at_shutdown:
            os.kill(os.getpid(), signal.SIGTERM)  # a stop, as ros2 launch escalates to; no KeyboardInterrupt
            deadline = time.monotonic() + 5.0
            while rclpy.ok() and time.monotonic() < deadline:
                time.sleep(0.001)
            raise RuntimeError(TAKE_ERROR)
        if self.exit_after and time.monotonic() - self.started > self.exit_after:
            sys.exit(0)

    def destroy_node(self):
        while self.hang:
            pass
        if self.slow_save:
            print("saving", flush=True)
            time.sleep(SLOW_SAVE_S)  # a signal handler that returns lets the sleep go on (PEP 475)
            Path(self.slow_save).write_text("complete")
        return super().destroy_node()


if __name__ == "__main__":
    spin(FaultNode)
