"""Rewards of the report (no ROS): the original code's, and the one the report's text describes.

`original` (the original code, both algorithms; `reward()`): a sum over the five state sensors of the next state.
Front sensors (left diagonal, front, right diagonal): level -1, 0, 1, 2 give -100, 5, 15, 25.
Side sensors (left, right): level 2 gives 25, level 1 gives 15, anything else -20.
It ignores the action, so spinning in place where every sonar reads far (125 per step) is optimal.

`report_text` (qpicar-thesis.txt section 3.2.1: "the reward of moving forward is the greatest one, while turning
right and left have the same reward. When the distance between the car and the boundaries of the circle gets
closer to crash distance, the agent takes penalty"): an action term, forward above the two equal turns, plus a
penalty per state sensor that grows as it nears the crash distance. Spinning in place earns TURN_REWARD (0) per
step; driving forward earns FORWARD_REWARD (10), so a lap with forward steps that keeps every sonar at least at
level 1 earns more than spinning (test/test_reward.py; msg_notes/sim.md).

`task` (msg_notes/car_learner.md; what the DQN on input=car learns and the diagnosis scores: the cem search is
judged by policy_search.fitness instead, and its reward:=task only picks what it logs): what the user wants of the
car, and nothing about how: TASK_STEP for every control step without a crash, TASK_FORWARD (the agent's
task_forward) more when that step drove straight ahead, TASK_CRASH for the step that ends in a crash. It reads
neither the levels nor the ranges, so a policy cannot earn by hugging a level threshold. Per control step, a policy
crashing every c seconds at forward share f earns TASK_STEP + f * TASK_FORWARD + TASK_CRASH * period / c. At 0.25 s
a step a crash costs as much as 1000 forward steps (250 s of driving straight instead of turning), so time without a
crash comes first and forward driving breaks the ties: the reactive controller (a crash every ~69 s at 15 % forward)
earns -1.24 a step, the full-lock circle (every ~34 s, never forward) -3.18, and driving straight into a crash every
30 s -3.17; a policy that crashes every 300 s at 20 % forward earns 0.18.

Every reward has the signature reward(action, next_levels, crash=False) in REWARDS (`crash`: the step ended in a
crash; the report's rewards see it in the levels instead). The agent parameter `reward` picks one for
AgentCore, the headless runner and the gym env (default DEFAULT_REWARD; msg_notes/agent.md says why).
"""
from collections.abc import Sequence

from qpicar_ros.core.layout import ACTION_FORWARD, FRONT_SENSORS, STATE_SENSORS

FRONT_REWARD = {-1: -100.0, 0: 5.0, 1: 15.0, 2: 25.0}
SIDE_REWARD = {2: 25.0, 1: 15.0}
SIDE_OTHERWISE = -20.0

# report_text: forward earns the most, both turns the same; the penalty grows toward the crash distance.
# Turning earns nothing, so spinning in place earns 0 per step while any lap with forward steps and no sensor
# near the wall earns more; a lap close to the wall (level 0) costs more than its forward steps earn.
FORWARD_REWARD = 10.0
TURN_REWARD = 0.0
PROXIMITY_PENALTY = {-1: -100.0, 0: -5.0, 1: -1.0, 2: 0.0}  # per state sensor, by level

TASK_STEP = 0.5
TASK_FORWARD = 0.5
TASK_CRASH = -500.0


def _check(next_levels: Sequence[int]) -> None:
    if len(next_levels) != len(STATE_SENSORS):
        raise ValueError(f"expected {len(STATE_SENSORS)} levels, got {len(next_levels)}")


def reward(next_levels: Sequence[int]) -> float:
    """The original code's reward of arriving in the state with these five levels (STATE_SENSORS order)."""
    _check(next_levels)
    total = 0.0
    for name, lv in zip(STATE_SENSORS, next_levels, strict=True):
        if name in FRONT_SENSORS:
            total += FRONT_REWARD[lv]
        else:
            total += SIDE_REWARD.get(lv, SIDE_OTHERWISE)
    return total


def original_reward(_action: int, next_levels: Sequence[int], _crash: bool = False) -> float:
    return reward(next_levels)


def report_text_reward(action: int, next_levels: Sequence[int], _crash: bool = False) -> float:
    """The report text's reward of taking `action` and arriving in the state with these five levels."""
    _check(next_levels)
    action_term = FORWARD_REWARD if action == ACTION_FORWARD else TURN_REWARD
    return action_term + sum(PROXIMITY_PENALTY[lv] for lv in next_levels)


def task_reward(action: int, _next_levels: Sequence[int], crash: bool = False, forward: float = TASK_FORWARD) -> float:
    """Time without a crash, and forward driving (see the module); `forward`: the agent's task_forward."""
    if crash:
        return TASK_CRASH
    return TASK_STEP + (forward if action == ACTION_FORWARD else 0.0)


REWARDS = {"original": original_reward, "report_text": report_text_reward, "task": task_reward}
DEFAULT_REWARD = "report_text"  # spinning in place is not optimal under it (msg_notes/agent.md)
