env:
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
algo:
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
  name: pole_placement
  K:
  - 5.83
  - 1.83
omega: 0.01
sessions: 10
episodes: 1000
steps: 1500
seed: 0
engine: fast
jobs: null
out: /work/main/runs/reproduce_mpql
