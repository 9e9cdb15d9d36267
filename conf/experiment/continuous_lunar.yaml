# @package _global_
# Beyond DQN: SAC and TD3, tutored and not, on LunarLanderContinuous (conf/env/lunar_continuous.yaml),
# beside the tutor alone ((5.17)-(5.19) on the two throttles) and random; S = 5
# (results/beyond/continuous/lunar/):
#   ctrl-bench run experiment=continuous_lunar out=runs/continuous/lunar
defaults:
  - override /env: lunar_continuous
  - override /algo: sac
env:
  sac:
    learning_starts: 1000  # ours: zoo's 10,000 uniform steps would fill most of this budget
  td3:
    learning_starts: 1000  # ours, as for SAC
omega: 0.1               # ours, as on the continuous pendulum
sessions: 5
episodes: 50             # ours: our CPU budget (zoo trains SAC 500,000 steps and TD3 300,000)
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      algo: sac,ctsac,td3,cttd3,tutor,random
