"""A ROS domain of the run's own, with the experiment's monitor node listening in it."""
import time
from dataclasses import dataclass

# Discovery on localhost takes well under this; a domain with any node in it after it is someone else's.
DOMAIN_CHECK_S = 1.0
DOMAIN_TRIES = 10


@dataclass
class PrivateDomain:
    env: dict  # the environment for the graph's processes (ROS_DOMAIN_ID set)
    context: object  # rclpy Context of this process in that domain
    executor: object  # the executor on the context spinning the monitor (qpicar_ros/ros/executors.py)
    monitor: object  # sim_bridge.experiment.run_monitor.RunMonitorNode

    def close(self) -> None:
        self.executor.remove_node(self.monitor)
        self.monitor.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


def claim_private_domain(executor: str = "single") -> PrivateDomain:
    """A claimed ROS domain that no node uses, its monitor spun by an `executor` (core.node_params.EXECUTORS).

    ros_env.claim_domain_id only knows the domains other claimers hold; a manual run with
    ROS_DOMAIN_ID=N does not take the lock, and its nodes would talk to ours (foreign
    cmd_vel, sonars, clocks), so a domain with any node already in it is skipped.
    """
    from qpicar_ros.ros.ros_env import isolated_env

    busy = []
    for _ in range(DOMAIN_TRIES):
        domain = _open(isolated_env(), executor)
        deadline = time.monotonic() + DOMAIN_CHECK_S
        while time.monotonic() < deadline and not domain.monitor.foreign_nodes():
            domain.executor.spin_once(timeout_sec=0.05)
        foreign = domain.monitor.foreign_nodes()
        if not foreign:
            return domain
        busy.append(f"{domain.env['ROS_DOMAIN_ID']} ({', '.join(foreign[:3])})")
        domain.close()
    raise RuntimeError(f"no free ROS domain: in use by unlocked runs: {'; '.join(busy)}")


def _open(env: dict, kind: str) -> PrivateDomain:
    import rclpy
    from rclpy.context import Context

    from qpicar_ros.ros.executors import make_executor
    from sim_bridge.experiment.run_monitor import RunMonitorNode

    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    executor = make_executor(kind, context)
    monitor = RunMonitorNode(context=context)
    executor.add_node(monitor)
    return PrivateDomain(env, context, executor, monitor)
