# The agent node (msg_notes/agent.md). Defaults are the report's (FACTS.md); times in seconds of ROS time.
# Every key repeats the default of its dataclass field (qpicar_ros/core/params.py; test/test_params.py checks
# name, type, range and value): change a default in the code, deviate per graph in qpicar_ros/core/graphs.py or on
# the command line (name:=value).
agent:
  ros__parameters:
    use_stamped_cmd_vel: false  # true: cmd_vel is TwistStamped stamped with the tick it answers (the sim graph)
    executor: events            # events: rclpy's EventsExecutor (SingleThreaded where rclpy has none) | single
    algorithm: qlearning        # qlearning | dqn | cem (policy search over input=car: msg_notes/agent.md)
    policy: learner             # learner | random | full_left | reactive (a fixed baseline, never learns)
    reward: report_text         # report_text | original | task (msg_notes/agent.md: why report_text; task for cem)
    task_forward: 0.5           # reward=task: earned on top of the step by a step driven straight ahead
    learn: true                 # false: greedy evaluation of the loaded policy (no updates, no saves)
    seed: 0
    checkpoint: ""              # empty: <user data dir>/agent_<algorithm>.npz|.pt; loaded if present
    overwrite: false            # true: start a new run and replace the checkpoint file
    autosave_every: 10          # episodes (0: only at shutdown)
    epsilon_start: 0.7
    epsilon_decay: 0.005        # per episode
    epsilon_min: 0.005
    exploration: uniform        # uniform (the report's epsilon-greedy) | reactive (half the reactive controller's)
    stats_window: 10            # episodes in the progress mean
    q_learning_rate: 0.01       # Q-learning alpha
    q_gamma: 0.1
    dqn_mode: thesis            # thesis (online SGD, no replay) | modern (replay, Double DQN, Huber, Adam)
    activation: relu            # relu | tanh | softplus
    input: levels               # levels | ranges (dqn only) | car (cem, dqn: ranges, their ages, last actions)
    hidden: [15]
    dqn_learning_rate: 0.01
    dqn_gamma: 0.3
    target_sync_steps: 100
    reward_scale: 0.01          # DQN only; 1.0 diverges with SGD at lr 0.01 (msg_notes/agent.md)
    buffer_size: 10000          # modern only
    batch_size: 32              # modern only
    learning_starts: 200        # modern only
    max_grad_norm: 10.0         # modern only
    n_step: 1                   # modern only: n-step returns
    cem_population: 16          # cem: candidates per generation
    cem_elite: 4                # cem: the best candidates the next generation is fitted to
    cem_initial_std: 1.0        # cem: std of the first generation's weights
    cem_noise: 0.01             # cem: added to the elite's weight variance each generation
    cem_candidate_steps: 240    # cem, learn=true: a candidate drives until a crash or this many steps (60 s)
    # The car model (qpicar_ros/core/car_model.py): the same four keys in sim, agent, recovery and hardware, so a
    # graph-wide wheelbase:= or max_steering:= reaches every node that turns steering into a turn rate or back.
    wheelbase: 0.14             # m
    max_steering: 0.7853981633974483  # rad (45 deg) either side of straight
    forward_speed: 0.25         # m/s, every learning action
    reverse_speed: 0.25         # m/s (magnitude), the recovery reverse
    ranges_window: 0.05         # input=ranges: line-up tolerance of ranges to a state's stamp
    diagnostics_period: 1.0     # /diagnostics period (wall s)
    recovery_timeout: 8.0      # a recovery without recovery/end for longer (sensor s) is silent: stop the car
    control_period: 0.25        # s of sensor time: at most one action per period, sooner states dropped (rate guard)
    clock_timeout: 2.0          # use_sim_time: /clock still for longer (wall s) is stopped: ERROR, car stopped
    tensorboard_dir: ""         # empty: off; a folder: per-episode scalars for TensorBoard (pip install '.[tensorboard]')
