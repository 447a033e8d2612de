"""The ROS-free learning core: what the agent sees, how it is paid, the learners, their checkpoints, AgentCore.

agent.py           AgentCore (choose, learn, episodes) and load_or_create; agent_config.py, every hyperparameter
observation.py     a state as a Q-table row, a network input or the car observation
reward.py          the rewards; schedule.py, epsilon; baselines.py, the fixed policies
qlearning.py       the 243 x 3 Q-table; dqn.py (dqn_config.py, optim.py) the DQN; policy_search.py, cem
checkpoint.py      .npz and torch files; scalar_log.py, training curves for TensorBoard

May import: the standard library, numpy, core and learning; torch only where a DQN (or TensorBoard) needs it,
in dqn.py and optim.py, which are imported for a DQN alone, and inside functions elsewhere. No rclpy.
"""
