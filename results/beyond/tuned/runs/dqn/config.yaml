env:
  _target_: ctrl_bench.scenarios.gym.GymScenario
  name: gym
  id: CartPole-v1
  kwargs: {}
  steps: 500
  goal_return: 475.0
  grid: null
  error:
  - 2
  settle_radius: 0.05
  dqn:
    net_arch:
    - 256
    - 256
    learning_rate: 0.0001
    gamma: 0.99
    epsilon: 0.05
    buffer_size: 100000
    batch_size: 64
    snapshot_episode: 150
algo:
  _target_: ctrl_bench.agents.catalog.DQN
  name: dqn
  policy: mlp
  net_arch:
  - 256
  - 256
  learning_rate: 0.0024363304122915256
  gamma: 0.99
  epsilon: 0.1018998903605927
  buffer_size: 100000
  batch_size: 64
  learning_starts: 0
  snapshot_episode: 150
tutor:
  _target_: ctrl_bench.tutors.cartpole.LQRTutor
  name: cartpole_lqr
  Q:
  - 1.0
  - 1.0
  - 10.0
  - 1.0
  R: 0.1
omega: 0.01
sessions: 10
episodes: 150
steps: 500
seed: 2026
engine: fast
jobs: null
session: null
checkpoint_every: 0
fresh: false
save_model: true
log: null
out: /work/tuned/runs/tuned/rerun/dqn
