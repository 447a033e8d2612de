# The online budget (issue: at most 75 simulated minutes per seed, through the agent's own code, as the car would
# learn): qpicar sweep --file docs/results/online/online.yaml --out docs/results/online
seeds: 5
path: headless
curve_every_min: 15
eval_minutes: 10
eval_runs: 1
configurations:
  - {row: dqn_modern, name: cem_online, minutes: 75, set: {agent: {algorithm: cem, input: car, reward: task}}}
  - {row: dqn_modern, name: dqn_car_guided, minutes: 75, set: {agent: {input: car, reward: task, exploration: reactive, dqn_gamma: 0.95, n_step: 4, dqn_learning_rate: 0.001, hidden: [64, 64], reward_scale: 0.1, buffer_size: 20000, learning_starts: 500, target_sync_steps: 500}}}
