"""The recorder node: every topic (or the ones listed) to an MCAP file (`ros2 run qpicar_ros recorder`).

    ros2 run qpicar_ros recorder --ros-args -p output:=run.mcap            # all topics until Ctrl-C
    qpicar launch sim record:=true recorder.output:=run.mcap              # beside a training graph

The node form of `qpicar record` (msg_notes/cli.md), for graphs: the same TopicRecorder and McapRecording.
The file is complete (index, summary, its final name) once the node is destroyed, on Ctrl-C or SIGTERM.
"""
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from qpicar_ros.atomic_io import user_data_dir
from qpicar_ros.node_runner import spin
from qpicar_ros.params import declare
from qpicar_ros.recording import COMPRESSIONS, McapRecording
from qpicar_ros.topic_recorder import TopicRecorder


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        output = declare(self, "output", "", "MCAP file to write (empty: <data dir>/recordings/<date-time>.mcap)",
                         read_only=True)
        overwrite = declare(self, "overwrite", False, "replace the output if it exists", read_only=True)
        compression = declare(self, "compression", "zstd", "chunk compression", choices=tuple(sorted(COMPRESSIONS)),
                              read_only=True)
        # Typed declaration: an empty list default would be typed BYTE_ARRAY by rclpy and refuse strings.
        self.declare_parameter("topics", Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description="topics to record (empty: every topic, also those that appear later)", read_only=True))
        topics = list(self.get_parameter_or("topics", Parameter("topics", value=[])).value or [])
        path = output or str(user_data_dir() / "recordings" / f"{time.strftime('%Y%m%d-%H%M%S')}.mcap")
        self.recording = McapRecording(path, overwrite=overwrite, compression=compression)
        self.recorder = TopicRecorder(self, self.recording, topics or None,
                                      use_sim_time=self.get_parameter("use_sim_time").value)
        self.get_logger().info(f"recording {', '.join(topics) or 'every topic'} to {path}")

    def destroy_node(self):
        if not self.recording.closed:
            try:
                path = self.recording.close()
                self.get_logger().info(f"{path}: {self.recording.message_count} messages on "
                                       f"{len(self.recorder.topics)} topics")
            except FileExistsError as err:
                self.get_logger().error(str(err))
        return super().destroy_node()


def main(args=None):
    spin(RecorderNode, args)


if __name__ == "__main__":
    main()
