"""Replaying a headless run in the Gymnasium env: same parameters, seeds and actions must give the same run."""
from qpicar_ros.core.crashlog import CrashLogWriter
from sim_bridge.gym_env import QPiCarEnv
from sim_bridge.headless import HeadlessRun, graph_parameters


def headless_decisions(overrides: dict, t_end: float) -> list[tuple[float, tuple, int]]:
    """(time, pose, action) of every state the headless run's agent answered, up to `t_end` simulated s."""
    run = HeadlessRun(overrides)
    decisions = []
    act = run.agent.act

    def recording_act(levels, crash, ranges=None, now=0.0, ages=None):
        action = act(levels, crash, ranges, now, ages)
        if action is not None:
            decisions.append((now, run.result.pose, action))  # run.result: the World step this state sensed
        return action

    run.agent.act = recording_act
    run.run_until(t_end)
    run.close()
    return decisions


def gym_replay(overrides: dict, decisions, crash_log) -> list[tuple[float, tuple, int]]:
    """The env with the run's parameters and seeds, stepped with the recorded actions; its crashes go to
    `crash_log` (as the recovery node writes them). Returns (time, pose, action) of every state it acted on."""
    params = graph_parameters(overrides)
    env = QPiCarEnv(parameters=overrides, time_limit=1e9)
    _, info = env.reset(seed=params["sim"]["seed"], options={"recovery_seed": params["recovery"]["seed"]})
    writer = CrashLogWriter(crash_log)
    seen = []
    for _, _, action in decisions:
        seen.append((info["time"], info["pose"], action))
        _, _, terminated, _, info = env.step(action)
        if terminated:
            writer.append(info["time"] - info["crash_free_duration"], info["time"])
            _, info = env.reset()
            for start, end in info["reset_crashes"]:  # a crash on the state recovery handed back: recovered again
                writer.append(start, end)
    return seen
