"""The agent's sonar readings (input=ranges, car) into its tick's RangeLineup (msg_notes/agent.md, "Topics").

Three routes, by parameter: the five state sonars' `Range` topics and `sonar/set` (the default, the car graph);
`sonar/set` alone, whose readings the sim's sets carry (readings_from_set); or the state itself, which carries its
set's readings when the discretiser has readings_in_state (readings_from_state, the sim graphs: one message a
tick). Every route feeds the same: each reading at its capture stamp, then the set, then the state.
"""
from sensor_msgs.msg import Range
from std_msgs.msg import Int32MultiArray

from qpicar_ros.core.layout import SONAR_BY_NAME, STATE_SENSORS
from qpicar_ros.core.message_records import StateRecord
from qpicar_ros.core.sonar_input import STAMP_TOLERANCE
from qpicar_ros.ros.messages import decode_state, decode_state_readings, stamp_ns
from qpicar_ros.ros.ros_wiring import SonarSetSubscription, metadata_problem, set_readings, sonar_subscriptions


class AgentReadings:
    """`node` (the agent: get_clock, bad) subscribes what its route needs and feeds `tick` (an AgentSide)."""

    def __init__(self, node, tick, from_set: bool, from_state: bool):
        self.node, self.tick, self.from_state = node, tick, from_state
        self.states_without_readings = 0  # from_state: states that did not carry them (not used)
        self.ranges, self.sets = [], None
        if not from_state:
            self.ranges = [] if from_set else sonar_subscriptions(node, STATE_SENSORS, self._on_range)
            self.sets = SonarSetSubscription(node, self._on_set, STATE_SENSORS if from_set else None)

    def state(self, msg: Int32MultiArray) -> StateRecord | None:
        """The state in `msg` (ValueError for another layout); from_state: its readings fed first, and None for a
        state without them (counted, and a bad message to the node: its readings would never come)."""
        if not self.from_state:
            return decode_state(msg)
        record, sonar_set = decode_state_readings(msg)
        if sonar_set is None:
            self.states_without_readings += 1
            self.node.bad(f"state: no readings in it (readings_from_state:=true needs the discretiser's "
                          f"readings_in_state:=true); {self.states_without_readings} so far, not used")
            return None
        self._on_set(sonar_set, set_readings(sonar_set, STATE_SENSORS))
        return record

    def _on_range(self, name: str, msg: Range) -> None:
        problem = metadata_problem(name, msg)
        if problem is not None:  # not this sonar's reading (msg_notes/faults.md, "Sensor metadata")
            self.node.bad(f"{SONAR_BY_NAME[name].topic}: reading refused, not this sonar's: {problem}")
            return
        # Stamp 0 (a driver that does not stamp) is dated by the receive time, as the discretiser dates it; near
        # clock 0 it is the simulator's first tick (and the pings before it, capture_stamps), as there too.
        stamp, now_ns = stamp_ns(msg), self.node.get_clock().now().nanoseconds
        if stamp == 0 and now_ns > STAMP_TOLERANCE * 1e9:
            stamp = now_ns
        self.tick.range(name, msg.range, msg.min_range, msg.max_range, stamp)

    def _on_set(self, stamps, readings) -> None:
        for reading in readings:  # each at its capture stamp, then the set (ControlTick.sense)
            self.tick.range(*reading)
        self.tick.sonar_set(stamps.tick_ns, stamps.captures)
