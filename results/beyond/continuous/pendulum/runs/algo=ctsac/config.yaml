env:
  _target_: ctrl_bench.scenarios.pendulum.Pendulum
  name: pendulum_continuous
  reward: gym
  prize: 5.0
  prize_radius: 0.05
  goal_radius: 0.6
  goal_window: 100
  x0:
  - 3.141592653589793
  - 0.0
  x_max: 8.593
  x0_random: false
  prize_norm: state
  discretisation: nearest
  steps: 400
  dqn:
    net_arch:
    - 128
    - 64
    learning_rate: 0.001
    gamma: 0.99
    epsilon: 0.02
    buffer_size: 1000000
    batch_size: 64
    snapshot_episode: 50
  continuous: true
  engine: gym
  sac:
    learning_rate: 0.001
    snapshot_episode: 50
  td3:
    net_arch:
    - 400
    - 300
    learning_rate: 0.001
    gamma: 0.98
    buffer_size: 200000
    learning_starts: 10000
    action_noise: 0.1
    snapshot_episode: 50
    tau: 0.005
    train_freq:
    - 1
    - episode
    gradient_steps: -1
    policy_delay: 2
algo:
  name: ctsac
  engine: gym
  policy: mlp
  net_arch:
  - 256
  - 256
  learning_rate: 0.001
  gamma: 0.99
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 100
  snapshot_episode: 50
  kwargs:
    tau: 0.005
    train_freq: 1
    gradient_steps: 1
    ent_coef: auto
tutor:
  _target_: ctrl_bench.scenarios.pendulum.SaturatedFeedbackTutor
  name: saturated_feedback
  K:
  - 5.83
  - 1.83
  u_max: 2.0
omega: 0.1
sessions: 5
episodes: 50
steps: 400
seed: 0
engine: gym
jobs: null
session: null
checkpoint_every: 0
fresh: false
out: /work/main/runs/continuous/pendulum/algo=ctsac
