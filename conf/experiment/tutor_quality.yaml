# @package _global_
# What tutor quality buys (the thesis's closing conjecture, measured; results/beyond/tutor_quality/):
# CT-DQN, omega = 0.05, on the lunar lander at the scale of Table 5.7 (S = 3, E = 1000, N = 1000)
# under tutors of increasing quality. The thesis's tutor and DQN are Table 5.7's rows
# (results/deep/fast/); this sweep adds the others:
#   ctrl-bench run experiment=tutor_quality hydra/launcher=lockstep out=runs/tutor_quality/ctdqn
defaults:
  - override /env: lunar
  - override /algo: ctdqn
omega: 0.05              # Table 5.7's best-known CT-DQN row
sessions: 3
episodes: 1000
steps: 1000
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      tutor: lunar_vertical_0.25,lunar_vertical_0.5,lunar_heuristic
