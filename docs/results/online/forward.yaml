# The online budget's DQN with the chosen task_forward (docs/results/online/tuning: the smallest value that met the
# online bar on the tuning seeds): qpicar sweep --file docs/results/online/forward.yaml --out docs/results/online/forward
seeds: 5
path: headless
curve_every_min: 15
eval_minutes: 10
eval_runs: 1
configurations:
  - {row: dqn_modern, name: dqn_car_forward, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 7.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 500}}}
