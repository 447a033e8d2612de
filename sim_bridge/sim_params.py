"""The sim node's parameters (no ROS): the World's, the node's own and how it takes cmd_vel.

The sim node declares them (qpicar_ros.ros.ros_wiring.declare_params); the
headless runner builds the same dataclass from the graph's plain dict.
"""
from dataclasses import dataclass

from qpicar_ros.core import params
from qpicar_ros.core.node_params import CmdVelParams, ExecutorParams
from sim_bridge.world import WorldConfig


@dataclass(frozen=True)
class SimParams:
    world: WorldConfig = params.group(WorldConfig)  # the car model group too
    mode: str = params.field("realtime", "realtime: wall-clock timer; lockstep: one period per cmd_vel",
                             choices=("realtime", "lockstep"))
    real_time_factor: float = params.field(1.0, "realtime mode: simulated s per wall s", low=0.01, high=1000.0)
    lockstep_timeout: float = params.field(0.5, "lockstep mode: wall s without cmd_vel before advancing with a "
                                           "zero command (a silent commander)", low=0.001, high=60.0)
    cmd_timeout: float = params.field(0.5, "realtime mode: sim s without cmd_vel before the car stops (0: hold "
                                      "forever)", low=0.0, high=3600.0)
    seed: int = params.field(0, "seed of the start pose, sensor noise and resets", low=0, high=2**31 - 1)
    cmd_vel: CmdVelParams = params.group(CmdVelParams)
    spin: ExecutorParams = params.group(ExecutorParams)
    # A full marker array costs about as much as a tick to build and serialise: a lockstep sim draws at most this.
    markers_max_rate: float = params.field(10.0, "sim/markers: most arrays per wall second (0: one every tick)",
                                           low=0.0, high=10000.0)
    # record:=true sets it (graphs.graph_for): the recorder finds the sim's topics a second or two after start-up.
    hold_for_recorder: bool = params.field(False, "lockstep mode: publish tick 0 only once the recorder node "
                                           "subscribes to /clock, the sonars and sonar/set (a recording from tick 0)")
    # The sim graphs set it (graphs._sim_graph): without it tick 0 goes out before the agent, which imports torch
    # for seconds, listens, and the graph's first ticks come on lockstep_timeout with a zero command.
    hold_for_commander: str = params.field("", "lockstep mode: publish tick 0 only once the node of this name "
                                           "publishes cmd_vel and sonar/set has a subscriber (the graph's first "
                                           "command without timeout ticks before it); empty: do not wait")
    # The sim graphs name their discretiser and recovery: a qlearning agent is up before the sim, and at lockstep
    # speed a recovery node not yet matched to sonar/set missed the first crash.
    hold_for_readers: tuple[str, ...] = params.field((), "hold_for_commander: the nodes that must also subscribe "
                                                     "sonar/set before tick 0 (empty: any one subscriber)", array=str)
    hold_timeout: float = params.field(10.0, "hold_for_recorder, hold_for_commander: wall s to wait before starting "
                                       "without them", low=0.0, high=600.0)
