# Herding (3.4, 5.4.1): one herder pushes one target into ||x|| < rho_g; tabular agents only.
_target_: ctrl_bench.scenarios.herding.Herding  # the scenario class (ctrl_bench/scenarios/base.py)
name: herding
steps: 2000            # N: 100 s at dt = 0.05 s (not stated)
dt: 0.05               # simulation step (s), forward Euler (not stated)
mu: 1.0                # repulsion gain (3.13)
rho_t: 3.0             # true influence radius (3.14)
beta_max: 1.0          # max speed of the target's random velocity (3.15); not stated
redraw_every: 1.0      # Delta t (s) between redraws of that velocity (3.15); not stated
v_t_max: 9.0           # target speed cap (3.16)
v_h_max: 14.0          # herder speed cap (3.17)
rho_g: 5.0             # goal region radius (3.12)
target_radius: 15.0    # targets start this far from the goal, at a random angle; not stated
herder_radius: 20.0    # herders start this far from the goal, at a random angle; not stated
k1: 1.0                # reward gains of (3.18)-(3.21); not stated
k2: 1.0
k3: 1.0
k_bar: 1.0
k: 1.0
grid:                  # the tabular view of 3.4 (garbled there; our reading, see README)
  rho_hat: 1.0         # learning region: within rho_er = 1 m of the target (3.4: "a circle of radius rho_er")
  n_dist: 10           # distance bins, step rho_hat / 10 (3.4)
  n_angle: 10          # herder-angle bins around the target, step 2 pi / 10 (3.4)
  n_speed: 10          # target-speed bins over [0, v_t_max] (3.4 prints v_h_max / 50 steps)
  n_action_speeds: 10  # herder speeds, step v_h_max / 10 (3.4)
  n_headings: 20       # herder headings, step 2 pi / 20 (3.4)
