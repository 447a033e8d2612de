seeds: 3
path: headless
curve_every_min: 25
eval_minutes: 10
eval_runs: 1
configurations:
  - {row: dqn_modern, name: g09_fresh, minutes: 75, set: {agent: {dqn_gamma: 0.9}, sim: {sensing_ping_period: 0.0}}}
  - {row: dqn_modern, name: g09_ranges, minutes: 75, set: {agent: {dqn_gamma: 0.9, input: ranges}}}
  - {row: dqn_modern, name: g09_ideal, minutes: 75, set: {agent: {dqn_gamma: 0.9}, sim: {profile: ideal}}}
