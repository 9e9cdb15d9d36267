# @package _global_
# Beyond DQN: SAC and TD3, tutored and not, on the pendulum with gymnasium's continuous torque
# (conf/env/pendulum_continuous.yaml), beside the tutor alone (u = -K x saturated) and random;
# S = 5 (results/beyond/continuous/pendulum/):
#   ctrl-bench run experiment=continuous_pendulum out=runs/continuous/pendulum
defaults:
  - override /env: pendulum_continuous
  - override /algo: sac
env:
  reward: gym            # eq. (3.9), as Table 5.5's deep pendulum
omega: 0.1               # ours: the thesis's largest deep omega
sessions: 5
episodes: 50             # 50 x 400 = 20,000 steps: rl-baselines3-zoo's budget for SAC and TD3 on Pendulum
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      algo: sac,ctsac,td3,cttd3,tutor,random
