# Tabular inverted pendulum on gymnasium's Pendulum-v1 (thesis 3.3.1, 5.4.2).
_target_: ctrl_bench.scenarios.pendulum.Pendulum  # the scenario class (ctrl_bench/scenarios/base.py)
name: pendulum
reward: prize          # prize: eq. (3.8) | gym: eq. (3.9)
prize: 5.0             # rho_bar of the prize function (5.6), 5.4.2
prize_radius: 0.05     # theta of (5.6): prize while ||x|| < 0.05, 5.4.2
goal_radius: 0.6       # goal neighbourhood ||x_k|| < 0.6, 3.3.1; also the settling band for k_s
goal_window: 100       # N_hat: the thesis leaves it open; goal = within 0.6 over the last 100 of 400 steps
x0: [3.141592653589793, 0.0]   # fixed initial condition: hanging down at rest (thesis: "the same initial condition")
x_max: 8.593           # e_s/x_max normaliser of Tables 5.3-5.4: ||[pi, 8]||, the largest state; thesis leaves x_max open
# Structural choices the thesis leaves open (the calibration of results/tabular/calibration/ searches them):
x0_random: false       # true: tabular training episodes start at Pendulum-v1's random reset (greedy rollout: x0)
prize_norm: state      # the prize (5.6) while ||x|| < prize_radius (state) or |theta| < prize_radius (angle)
discretisation: nearest  # a state's grid point: the nearest (nearest) or the left end of its interval (interval)
steps: 400             # N (3.3.1, 5.4.2)
dqn:                   # Appendix A.1, deep agents on the pendulum (algo=dqn / ctdqn)
  net_arch: [128, 64]
  learning_rate: 0.001
  gamma: 0.99
  epsilon: 0.02
  buffer_size: 1000000
  batch_size: 64
  snapshot_episode: 50 # control metrics of the greedy policy after 50 episodes (5.4.2)
