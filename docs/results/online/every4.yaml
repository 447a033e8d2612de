# The online budget's DQN as forward.yaml's, learning one mini-batch every 4 transitions (train_frequency 4, the
# target synced every 125 learning steps: every 500 transitions, as there) with task_forward 10: the configuration
# of docs/results/online/train_frequency/k4.yaml that met the online bar on the tuning seeds (its README). The
# online mode through the ROS graph (scripts/bench_online_speed.py):
#   qpicar sweep --file docs/results/online/every4.yaml --out docs/results/online/every4 --workers 2 --no-figures
seeds: 5
path: headless
curve_every_min: 15
eval_minutes: 10
eval_runs: 1
configurations:
  - {row: dqn_modern, name: dqn_car_every4, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 10.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 125, train_frequency: 4}}}
