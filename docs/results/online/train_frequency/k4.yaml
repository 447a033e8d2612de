seeds: 5
path: headless
curve_every_min: 75
eval_minutes: 10
eval_runs: 1
configurations:
  - {row: dqn_modern, name: dqn_fwd7_k4, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 7.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 125, train_frequency: 4}}}
  - {row: dqn_modern, name: dqn_fwd10_k4, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 10.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 125, train_frequency: 4}}}
  - {row: dqn_modern, name: dqn_fwd14_k4, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 14.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 125, train_frequency: 4}}}
