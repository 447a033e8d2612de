# The online budget's DQN with the chosen train_frequency and task_forward (docs/results/online/tuning: one mini-batch
# every 4 transitions, so that it trains through the ROS graph no slower than DQN (ReLU), and the smallest
# task_forward that met the online bar on the tuning seeds at that frequency):
#   qpicar sweep --file docs/results/online/forward.yaml --out docs/results/online/forward
seeds: 5
path: headless
curve_every_min: 15
eval_minutes: 10
eval_runs: 1
configurations:
  - {row: dqn_modern, name: dqn_car_forward, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 10.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 125, train_frequency: 4}}}
