"""The recorder node: every topic (or the ones listed) to an MCAP file (`ros2 run qpicar_ros recorder`).

    ros2 run qpicar_ros recorder --ros-args -p output:=run.mcap            # all topics until Ctrl-C
    qpicar launch sim record:=true recorder.output:=run.mcap              # beside a training graph

The node form of `qpicar record` (msg_notes/cli.md), for graphs: the same TopicRecorder and McapRecording.
The file is complete (index, summary, its final name) once the node is destroyed, on Ctrl-C or SIGTERM.
"""
import signal
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from qpicar_ros.core.node_params import RecorderParams
from qpicar_ros.core.paths import user_data_dir
from qpicar_ros.recording.subscriber import TopicRecorder, losses
from qpicar_ros.recording.writer import McapRecording
from qpicar_ros.ros.node_runner import spin
from qpicar_ros.ros.ros_wiring import OK, WARN, Diagnostics, declare_params, diagnostic_status

DIAGNOSTICS_PERIOD = 1.0  # wall s


class RecorderNode(Node):
    PARAMETERS = (RecorderParams,)

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        config = declare_params(self, RecorderParams)
        topics = list(config.topics)
        path = config.output or str(user_data_dir() / "recordings" / f"{time.strftime('%Y%m%d-%H%M%S')}.mcap")
        self.recording = McapRecording(path, overwrite=config.overwrite, compression=config.compression)
        self.recorder = TopicRecorder(self, self.recording, topics or None,
                                      use_sim_time=self.get_parameter("use_sim_time").value,
                                      reliability=config.reliability)
        self.get_logger().info(f"recording {', '.join(topics) or 'every topic'} to {path}")
        self.diagnostics = Diagnostics(self)
        # Wall time: a recorder on a stalled /clock must still say it is alive.
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _publish_diagnostics(self) -> None:
        lost, queue_full = sum(self.recorder.lost.values()), sum(self.recorder.queue_full.values())
        message = f"recording to {self.recording.path}"
        if lost or queue_full:
            message += f"; {losses(self.recorder)}"
        self.diagnostics.publish([diagnostic_status(
            f"{self.get_name()}: recording", WARN if lost or queue_full else OK, message,
            {"messages": self.recording.message_count, "topics": len(self.recorder.topics),
             "lost": lost, "queue_full": queue_full})])

    def destroy_node(self):
        if not self.recording.closed:
            try:
                self.recorder.take()  # what arrived since the last batch
                path = self.recording.close()
                self.get_logger().info(f"{path}: {self.recording.message_count} messages on "
                                       f"{len(self.recorder.topics)} topics; {losses(self.recorder)}")
            except FileExistsError as err:
                self.get_logger().error(str(err))
        return super().destroy_node()


def main(args=None):
    # Ctrl-C and SIGTERM only end the spin: rclpy's handlers (installed by init) shut the context down and chain to
    # these no-ops, so no KeyboardInterrupt is raised inside a callback, where it could cut an MCAP record short.
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: None)
    spin(RecorderNode, args)


if __name__ == "__main__":
    main()
