# How the online DQN's task_forward was chosen (sim_bridge/car_results.py renders the table): each configuration
# trained like docs/results/online/online.yaml's dqn_car_guided, but for task_forward; each training seed's final
# policy then evaluated on the tuning seeds 200-204 (never the evaluation seeds 100-109), reactive too:
#   qpicar sweep --file docs/results/online/tuning/tuning.yaml --out OUT --workers 2 --no-figures
#   qpicar evaluate OUT/runs/<configuration>/seed<i>/checkpoint.pt --seeds 200-204 --json docs/results/online/tuning/<configuration>_seed<i>.json
#   qpicar evaluate reactive --seeds 200-204 --json docs/results/online/tuning/reactive.json
# The rule: the smallest task_forward whose row meets the online bar on these seeds only (the evaluation seeds
# were driven once, after the choice): lower bound of seconds per crash above reactive's mean, forward share at least its.
seeds: 5
path: headless
curve_every_min: 75
eval_minutes: 10
eval_runs: 1
configurations:
  - {row: dqn_modern, name: dqn_car_guided, minutes: 75, set: {agent: {input: car, reward: task, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 500}}}
  - {row: dqn_modern, name: dqn_fwd2, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 2.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 500}}}
  - {row: dqn_modern, name: dqn_fwd5, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 5.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 500}}}
  - {row: dqn_modern, name: dqn_fwd7, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 7.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 500}}}
  - {row: dqn_modern, name: dqn_fwd10, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 10.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 500}}}
  - {row: dqn_modern, name: dqn_fwd20, minutes: 75, set: {agent: {input: car, reward: task, task_forward: 20.0, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 500}}}
