env:
  _target_: ctrl_bench.scenarios.lunar.Lunar
  name: lunar_continuous
  goal_return: 200.0
  steps: 1000
  dqn:
    net_arch:
    - 128
    - 128
    learning_rate: 0.0001
    gamma: 0.99
    epsilon: 0.1
    buffer_size: 1000000
    batch_size: 64
    snapshot_episode: 500
  continuous: true
  engine: gym
  sac:
    net_arch:
    - 400
    - 300
    learning_rate: 0.00073
    gamma: 0.99
    buffer_size: 1000000
    batch_size: 256
    learning_starts: 1000
    snapshot_episode: 50
    tau: 0.01
    train_freq: 1
    gradient_steps: 1
    ent_coef: auto
  td3:
    net_arch:
    - 400
    - 300
    learning_rate: 0.001
    gamma: 0.98
    buffer_size: 200000
    learning_starts: 1000
    action_noise: 0.1
    snapshot_episode: 50
    tau: 0.005
    train_freq:
    - 1
    - episode
    gradient_steps: -1
    policy_delay: 2
algo:
  name: cttd3
  engine: gym
  policy: mlp
  net_arch:
  - 400
  - 300
  learning_rate: 0.001
  gamma: 0.98
  buffer_size: 200000
  batch_size: 256
  learning_starts: 1000
  snapshot_episode: 50
  action_noise: 0.1
  kwargs:
    tau: 0.005
    train_freq:
    - 1
    - episode
    gradient_steps: -1
    policy_delay: 2
    target_policy_noise: 0.2
    target_noise_clip: 0.5
tutor:
  _target_: ctrl_bench.scenarios.lunar.ThrottleTutor
  name: lunar_throttle
  K:
  - - 470.0
    - 474.7
    - 0.0
    - 0.0
  - - 0.0
    - 0.0
    - 470.0
    - 474.7
  T: 0.02
  m: 10.0
  F: 1000.0
omega: 0.1
sessions: 5
episodes: 50
steps: 1000
seed: 0
engine: gym
jobs: null
session: null
checkpoint_every: 0
fresh: false
out: /work/main/runs/continuous/lunar/algo=cttd3
