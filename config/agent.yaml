# The agent node (msg_notes/agent.md). Defaults are the report's (FACTS.md); times in seconds of ROS time.
# Every key repeats the default of its declaration (a params.field, qpicar_ros/core/params.py), which alone says
# its unit, range and meaning: `ros2 param describe agent <name>`, and the table in msg_notes/agent.md
# (test/test_params.py checks these values against it, test/test_param_docs.py the table). Change a default in the
# code, deviate per graph in qpicar_ros/core/graphs.py or on the command line (name:=value).
agent:
  ros__parameters:
    use_stamped_cmd_vel: false
    executor: events
    algorithm: qlearning
    policy: learner
    reward: report_text
    task_forward: 0.5
    learn: true
    seed: 0
    checkpoint: ""
    overwrite: false
    autosave_every: 10
    epsilon_start: 0.7
    epsilon_decay: 0.005
    epsilon_min: 0.005
    exploration: uniform
    stats_window: 10
    q_learning_rate: 0.01
    q_gamma: 0.1
    dqn_mode: thesis
    activation: relu
    input: levels
    hidden: [15]
    dqn_learning_rate: 0.01
    dqn_gamma: 0.3
    target_sync_steps: 100
    reward_scale: 0.01
    buffer_size: 10000
    batch_size: 32
    train_frequency: 1
    learning_starts: 200
    max_grad_norm: 10.0
    n_step: 1
    cem_population: 16
    cem_elite: 4
    cem_initial_std: 1.0
    cem_noise: 0.01
    cem_candidate_steps: 240
    cem_hidden: 0
    cem_reactive: false
    # The car model (qpicar_ros/core/car_model.py): the same four keys in sim, agent, recovery and hardware, so a
    # graph-wide wheelbase:= or max_steering:= reaches every node that turns steering into a turn rate or back.
    wheelbase: 0.14
    max_steering: 0.7853981633974483
    forward_speed: 0.25
    reverse_speed: 0.25
    ranges_window: 0.05
    diagnostics_period: 1.0
    recovery_timeout: 8.0
    control_period: 0.25
    clock_timeout: 2.0
    readings_from_set: false
    readings_from_state: false
    tensorboard_dir: ""
