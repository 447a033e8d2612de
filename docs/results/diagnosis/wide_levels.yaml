seeds: 3
path: headless
curve_every_min: 25
eval_minutes: 10
eval_runs: 1
configurations:
  - {row: dqn_modern, name: g09_wide, minutes: 75, set: {agent: {dqn_gamma: 0.9}, discretiser: {near_distance: 0.30, far_distance: 0.50}}}
  - {row: dqn_modern, name: g03_wide, minutes: 75, set: {discretiser: {near_distance: 0.30, far_distance: 0.50}}}
