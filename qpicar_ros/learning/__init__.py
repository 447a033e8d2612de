"""The ROS-free learning core: reward, epsilon schedule, Q-learning, DQN, checkpoints, AgentCore."""
