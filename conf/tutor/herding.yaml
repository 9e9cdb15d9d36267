# Lyapunov tutor (5.11)-(5.15): each herder goes to x_h = k x_t.
_target_: ctrl_bench.scenarios.herding.lyapunov_tutor  # the factory; the keys below but name are its arguments
name: lyapunov
K: [1.1]               # k of (5.14)-(5.15): the thesis only says k > 1
rho_er: 1.0            # the herders' estimate of the influence radius (5.11)
dt: ${env.dt}          # the env's time step (older configs: taken from the env; ctrl_bench/run/rundir.py)
v_h_max: ${env.v_h_max}  # the env's herder speed cap
