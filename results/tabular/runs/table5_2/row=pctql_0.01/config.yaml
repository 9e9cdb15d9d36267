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
  name: pctql
  alpha: 0.8
  gamma: 0.99
  epsilon: 0.05
  epsilon_c: 0.05
tutor:
  name: pole_placement
  K:
  - 5.83
  - 1.83
omega: 0.01
sessions: 10
episodes: 10000
steps: 400
seed: 0
engine: fast
jobs: null
out: /work/main/runs/reproduce/table5_2/row=pctql_0.01
