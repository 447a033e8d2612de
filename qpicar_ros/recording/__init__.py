"""Recording topics to MCAP, on the car or beside a graph: the writer, the live-topic subscriber and the node.

writer.py         McapRecording: CDR messages into an MCAP file rosbag2 reads (no ROS)
subscriber.py     TopicRecorder: raw subscriptions on an rclpy node, taken in batches into the writer
recorder_node.py  the recorder node (`ros2 run qpicar_ros recorder`); `qpicar record` (cli/commands/record.py) is
                  its CLI

Reading a recording back is the lab's: sim_bridge/reports/recording_reader.py.

May import: the standard library, core, ros and recording; rclpy, rosgraph_msgs and mcap.
"""
