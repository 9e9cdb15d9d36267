env:
  name: herding
  steps: 2000
  dt: 0.05
  mu: 1.0
  rho_t: 3.0
  beta_max: 1.0
  redraw_every: 1.0
  v_t_max: 9.0
  v_h_max: 14.0
  rho_g: 5.0
  target_radius: 15.0
  herder_radius: 20.0
  k1: 1.0
  k2: 1.0
  k3: 1.0
  k_bar: 1.0
  k: 1.0
  grid:
    rho_hat: 1.0
    n_dist: 10
    n_angle: 10
    n_speed: 10
    n_action_speeds: 10
    n_headings: 20
algo:
  name: ctql
  alpha: 0.8
  gamma: 0.99
  epsilon: 0.05
  epsilon_c: 0.05
tutor:
  name: lyapunov
  K:
  - 1.1
  rho_er: 1.0
omega: 0.01
sessions: 3
episodes: 200
steps: 2000
seed: 0
engine: fast
jobs: 1
session: null
fresh: false
out: /work/main/runs/herding/ctql
