env:
  _target_: ctrl_bench.scenarios.pendulum.Pendulum
  name: pendulum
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
algo:
  _target_: ctrl_bench.agents.catalog.MPQL
  name: mpql
  alpha: 0.8
  gamma: 0.99
  epsilon: 0.05
  epsilon_c: 0.0
  d_bar: 0.6
  k_s: 500
  k_p: 1000
  sigma: 1000.0
tutor:
  _target_: ctrl_bench.scenarios.pendulum.PolePlacementTutor
  name: pole_placement
  K:
  - 5.83
  - 1.83
omega: 0.01
sessions: 36
episodes: 1000
steps: 1500
seed: 103
engine: fast
jobs: null
session: null
checkpoint_every: 0
fresh: false
out: /work/main/runs/claims/mpql
