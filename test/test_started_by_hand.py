"""Nodes started one by one with their defaults, as `ros2 run qpicar_ros <node>` starts them (issue 22, item 6).

The sim stamps simulated time; a node started by hand runs on the wall clock unless told otherwise, so its
readings all look stale. It must say which parameter to set, and with it set the graph must work.
"""

from cli_helpers import Watched, receive_one_in
from std_msgs.msg import Int32MultiArray

from qpicar_ros.core.layout import STATE_TOPIC
from qpicar_ros.ros import launcher, ros_env

HINT = "--ros-args -p use_sim_time:=true"


def test_a_discretiser_started_by_hand_beside_the_sim_names_use_sim_time_and_with_it_gives_states(tmp_path):
    # A domain of its own: no other test's sim ticks /clock there (a second sim would refuse to start).
    env = dict(ros_env.isolated_env(), QPICAR_DATA_DIR=str(tmp_path / "data"), PYTHONUNBUFFERED="1")
    sim = Watched(launcher.executable_command("sim"), env)
    try:
        on_wall = Watched(launcher.executable_command("discretiser"), env)
        assert on_wall.wait_for("from the clock", 60), on_wall.text
        assert on_wall.stop() == 0, on_wall.text
        # The first such warning already says what to set (whether or not the node has discovered /clock yet).
        assert HINT in on_wall.first("from the clock"), on_wall.text

        on_clock = Watched([*launcher.executable_command("discretiser"), "--ros-args", "-p", "use_sim_time:=true"],
                           env)
        state = receive_one_in(env, Int32MultiArray, STATE_TOPIC, timeout=60)
        assert len(state.data) == 8  # five levels, the crash flag, the stamp
        assert on_clock.stop() == 0, on_clock.text
        assert on_clock.first("from the clock") is None, on_clock.text
    finally:
        assert sim.stop() == 0, sim.text
