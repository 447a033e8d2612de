"""A lockstep sim's tick 0, held until its readers and its commander are there (hold_for_recorder,
hold_for_commander in sim_params.SimParams).

Without it, tick 0 goes out as the sim starts: a recorder started beside it misses the first ticks, and an
agent that imports torch for seconds misses tick 0, so the graph's first command waits for a timeout tick.
"""
from qpicar_ros.core.graphs import RECORDER
from qpicar_ros.core.layout import CMD_VEL_TOPIC, SONAR_SET_TOPIC

# Wall s between checks: the graph's start-up waits at most this long after the last peer is there.
HOLD_POLL = 0.01


class TickZeroHold:
    """Holds tick 0 of `sim` (a SimNode) and calls `release(first)` once nothing is missing for it, or after
    `timeout` wall s (a warning naming what is missing). `commander`: the name of the node whose cmd_vel
    publisher tick 0 waits for ("": none); `readers`: the nodes that must subscribe sonar/set too. Names, not
    any publisher or subscriber: the recovery node publishes cmd_vel too, seconds before a DQN agent is up."""

    def __init__(self, sim, first, recorder: bool, commander: str, timeout: float, release, readers=()):
        self.sim, self.first, self.timeout, self.release = sim, first, timeout, release
        self.commander, self.readers = commander, tuple(readers)
        self.waits_for = {"recorder": recorder, f"commander ({commander})": bool(commander)}
        self.start_ns = sim.wall.now().nanoseconds
        self.timer = sim.create_timer(HOLD_POLL, self._check, clock=sim.wall)

    def missing(self) -> list[str]:
        """What tick 0 still waits for: the recorder on every tick topic (hold_for_recorder); the commander's
        cmd_vel publisher and a subscriber of sonar/set (hold_for_commander: the graph's agent and sensing nodes)."""
        sim, missing = self.sim, []
        if self.waits_for["recorder"]:
            tick_topics = [p.topic_name for p in (sim.clock_pub, *sim.range_pubs, sim.set_pub)]
            missing += [f"the recorder on {t}" for t in tick_topics if RECORDER.name not in
                        {i.node_name for i in sim.get_subscriptions_info_by_topic(t)}]
        if self.commander:
            if self.commander not in {i.node_name for i in sim.get_publishers_info_by_topic(CMD_VEL_TOPIC)}:
                missing.append(f"{self.commander}'s {CMD_VEL_TOPIC} publisher")
            readers = {i.node_name for i in sim.get_subscriptions_info_by_topic(sim.set_pub.topic_name)}
            if not self.readers and not readers:
                missing.append(f"a {SONAR_SET_TOPIC} subscriber")
            missing += [f"{n}'s {SONAR_SET_TOPIC} subscription" for n in self.readers if n not in readers]
        return missing

    def _check(self) -> None:
        missing = self.missing()
        waited = (self.sim.wall.now().nanoseconds - self.start_ns) * 1e-9
        if missing and waited < self.timeout:
            return
        if missing:
            self.sim.get_logger().warning(f"no {', '.join(missing)} after {waited:.1f} s: starting without")
        else:
            waited_for = " and ".join(k for k, on in self.waits_for.items() if on)
            self.sim.get_logger().info(f"tick 0 after {waited:.2f} s of waiting for the {waited_for}")
        self.sim.destroy_timer(self.timer)
        self.release(self.first)
