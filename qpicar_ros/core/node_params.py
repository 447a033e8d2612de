"""The parameters of the discretiser, recovery and agent nodes beyond their cores' configs (no ROS, no torch).

Each node declares its dataclasses with qpicar_ros.ros.ros_wiring.declare_params
(PARAMETERS of the node class); sim_bridge/headless.py builds the same ones
from the graph's plain dicts (qpicar_ros.core.params.build).
"""
from dataclasses import dataclass

from qpicar_ros.core import params
from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.discretise import Thresholds
from qpicar_ros.core.recovery import RecoveryConfig

# The recorder's subscriptions (qpicar_ros/recording/subscriber.py): the publishers' reliability (the default, as
# ros2 bag record), or best-effort.
RELIABILITIES = ("match", "best_effort")
# The executors a node may spin on (ExecutorParams.executor); qpicar_ros/ros/executors.py makes them.
EXECUTORS = ("events", "single")


@dataclass(frozen=True)
class CmdVelParams:
    """How a node publishes (or the sim takes) cmd_vel: qpicar_ros/ros/cmd_vel.py."""

    use_stamped_cmd_vel: bool = params.field(
        False, "cmd_vel is geometry_msgs/TwistStamped, stamped with the sensor time it answers")


@dataclass(frozen=True)
class ExecutorParams:
    """Which rclpy executor the node's process spins on (qpicar_ros/ros/executors.py; node_runner.spin)."""

    executor: str = params.field(EXECUTORS[0], "events: rclpy's EventsExecutor (the SingleThreadedExecutor where "
                                 "rclpy has none); single: the SingleThreadedExecutor", choices=EXECUTORS)


@dataclass(frozen=True)
class SonarTrustParams:
    """Which sonar readings a node trusts (qpicar_ros/core/sonar_input.py; msg_notes/faults.md, "Stamps")."""

    stamp_tolerance: float = params.field(5.0, "a Range stamped further than this from the node's clock (future or "
                                          "past, s) is not used", low=0.01, high=3600.0)
    no_echo_timeout: float = params.field(30.0, "a sonar reading only +inf (no echo) for longer than this (s, ROS "
                                          "time) is flagged stuck", low=0.1, high=86400.0)


def readings_from_set_field(readings: str = "the sonar readings",
                            instead: str = "the Range topics: one message a tick instead of seven"):
    """`readings`: what the node takes from sonar/set; `instead`: what it then does not subscribe."""
    return params.field(False, f"take {readings} from sonar/set (the sim's sets carry them; the sim graph sets "
                        f"true) instead of {instead}")


# Under use_sim_time (discretiser, agent): above the sim's lockstep_timeout (0.5 s), by which a lockstep sim
# waiting for a slow agent still ticks; a killed sim is heard sooner, by /clock's liveliness and silence
# (liveliness.ClockWatch).
def clock_timeout_field():
    return params.field(2.0, "use_sim_time: /clock not advancing for longer than this (wall s) is a stopped clock: "
                        "diagnostics ERROR and the car stopped (a killed sim is noticed within about 0.7 s)",
                        low=0.6, high=60.0)


@dataclass(frozen=True)
class DiscretiserParams:
    thresholds: Thresholds = params.group(Thresholds)  # writable at run time (the node checks them)
    stale_timeout: float = params.field(0.5, "a sonar without a valid reading for longer than this (s, ROS time) "
                                        "is stale", low=0.01, high=60.0)
    stale_check_period: float = params.field(0.1, "period of the stale check and of the zero Twist while stale "
                                             "(s, ROS time)", low=0.01, high=10.0)
    diagnostics_period: float = params.field(1.0, "period of /diagnostics (wall s)", low=0.1, high=60.0)
    clock_timeout: float = clock_timeout_field()
    readings_from_set: bool = readings_from_set_field()
    readings_in_state: bool = params.field(False, "with readings_from_set: each state carries its set's readings of "
                                           "the state sonars too, for an input=car agent's readings_from_state (the "
                                           "sim graph sets both true)")
    sonar_trust: SonarTrustParams = params.group(SonarTrustParams)
    cmd_vel: CmdVelParams = params.group(CmdVelParams)
    spin: ExecutorParams = params.group(ExecutorParams)


@dataclass(frozen=True)
class RecoveryParams:
    recovery: RecoveryConfig = params.group(RecoveryConfig)  # the crash rule's thresholds and the car model too
    seed: int = params.field(0, "seed of the random reverse steerings", low=0, high=2**31 - 1)
    stale_timeout: float = params.field(0.5, "no tick while a needed sonar has no valid reading for longer than "
                                        "this, s", low=0.01, high=60.0)
    crash_log: str = params.field("", "crash-log CSV path; empty: <user data dir>/crash_log.csv")
    diagnostics_period: float = params.field(1.0, "period of /diagnostics (wall s)", low=0.1, high=60.0)
    readings_from_set: bool = readings_from_set_field()
    sonar_trust: SonarTrustParams = params.group(SonarTrustParams)
    cmd_vel: CmdVelParams = params.group(CmdVelParams)
    spin: ExecutorParams = params.group(ExecutorParams)


@dataclass(frozen=True)
class AgentNodeParams:
    """The agent node's parameters besides its learner's (qpicar_ros.learning.agent.AgentConfig)."""

    car: CarModel = params.group(CarModel)
    checkpoint: str = params.field("", "checkpoint file, loaded if present; empty: "
                                   "<user data dir>/agent_<algorithm>.npz|.pt")
    autosave_every: int = params.field(10, "save every this many episodes (0: only at exit)", low=0, high=1_000_000,
                                       read_only=False)
    overwrite: bool = params.field(False, "start a new run and replace an existing checkpoint file")
    ranges_window: float = params.field(0.05, "input=ranges: a range belongs to a state when at most this much "
                                        "older than the state's stamp, s", low=0.0, high=1.0)
    diagnostics_period: float = params.field(1.0, "period of /diagnostics (wall s)", low=0.1, high=60.0,
                                             read_only=False)
    recovery_timeout: float = params.field(8.0, "a recovery without recovery/end for longer than this (s of sensor "
                                           "time; a whole one takes 3.5 s) is silent: the agent stops the car",
                                           low=1.0, high=600.0)
    control_period: float = params.field(0.25, "the control period, s of sensor time (the sim's and the car's): "
                                         "the agent acts on at most one state per period; states sooner are "
                                         "dropped and counted (rate_dropped); 0: no rate guard", low=0.0, high=10.0)
    clock_timeout: float = clock_timeout_field()
    readings_from_set: bool = readings_from_set_field(
        "the state sensors' readings (input=ranges, car)", "their five Range topics: one message a tick instead of six")
    readings_from_state: bool = params.field(False, "input=ranges, car: take the state sensors' readings from the "
                                             "state itself (the discretiser's readings_in_state), no sonar topic at "
                                             "all: one message a tick; readings_from_set then does nothing (the sim "
                                             "graph sets true)")
    cmd_vel: CmdVelParams = params.group(CmdVelParams)
    spin: ExecutorParams = params.group(ExecutorParams)
    tensorboard_dir: str = params.field("", "TensorBoard event files of per-episode scalars (crash-free time, epsilon, "
                                        "loss, reward) go here; empty: off (needs the tensorboard extra)")


@dataclass(frozen=True)
class RecorderParams:
    """The recorder node (qpicar_ros/recording/recorder_node.py); compression names as recording.writer.COMPRESSIONS."""

    output: str = params.field("", "MCAP file to write (empty: <data dir>/recordings/<date-time>.mcap)")
    overwrite: bool = params.field(False, "replace the output if it exists")
    compression: str = params.field("zstd", "chunk compression", choices=("lz4", "none", "zstd"))
    reliability: str = params.field(RELIABILITIES[0], "match: the publishers' reliability, as ros2 bag record; "
                                    "best_effort: best-effort subscriptions to volatile topics (latched ones "
                                    "reliable), a little cheaper for the graph", choices=RELIABILITIES)
    topics: tuple[str, ...] = params.field((), "topics to record (empty: every topic, also those that appear later)",
                                           array=str)
