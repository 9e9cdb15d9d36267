env:
  _target_: ctrl_bench.scenarios.herding.Herding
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
  _target_: ctrl_bench.agents.catalog.TUTOR
  name: tutor
  alpha: 0.8
  gamma: 0.99
  epsilon: 0.0
  epsilon_c: 0.0
tutor:
  _target_: ctrl_bench.scenarios.herding.lyapunov_tutor
  name: lyapunov
  K:
  - 1.1
  rho_er: 1.0
  dt: 0.05
  v_h_max: 14.0
omega: 0.01
sessions: 20
episodes: 5
steps: 2000
seed: 106
engine: fast
jobs: null
session: null
checkpoint_every: 0
fresh: false
out: /work/claims/runs/claims/herding/tutor
