"""A tiny sonar node for the CLI and launcher tests (run as a script; not collected by pytest).

Parameters: rate (Hz), frame_id, exit_after (s, 0 = never; then exits with
code 3), spawn_child (starts a long `sleep` so tests can check nothing the
node spawned outlives it). It writes its pid and its child's pid to
`pid_file` (if set) so tests can find every process it made.
"""
import os
import subprocess
import sys
import time

from rclpy.node import Node
from sensor_msgs.msg import Range

from qpicar_ros.ros.node_runner import spin


class TalkerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("talker", **kwargs)
        self.frame_id = self.declare_parameter("frame_id", "sonar_front_link").value
        rate = self.declare_parameter("rate", 20.0).value
        self.exit_after = self.declare_parameter("exit_after", 0.0).value
        pid_file = self.declare_parameter("pid_file", "").value
        self.child = None
        if self.declare_parameter("spawn_child", False).value:
            self.child = subprocess.Popen(["sleep", "1000"])
        if pid_file:
            with open(pid_file, "w") as f:
                f.write(f"{os.getpid()} {self.child.pid if self.child else 0}\n")
        self.pub = self.create_publisher(Range, "sonar/front", 10)
        self.started = time.monotonic()
        self.create_timer(1.0 / rate, self.tick)

    def tick(self):
        if self.exit_after and time.monotonic() - self.started > self.exit_after:
            sys.exit(3)
        msg = Range(radiation_type=Range.ULTRASOUND, field_of_view=0.5236, min_range=0.02, max_range=2.55)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.range = 0.5
        self.pub.publish(msg)


if __name__ == "__main__":
    spin(TalkerNode)
