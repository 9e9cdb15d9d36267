# @package _global_
# Beyond the thesis: gymnasium's MountainCar-v0 with an energy-pumping tutor (push along the
# velocity; ctrl_bench/tutors/mountaincar.py). CT-DQN vs DQN vs the tutor alone vs random,
# S = 5 (results/beyond/mountaincar/):
#   ctrl-bench run experiment=beyond_mountaincar out=runs/beyond/mountaincar
#   ctrl-bench table study --runs runs/beyond/mountaincar
defaults:
  - override /env: gym
  - override /algo: dqn
  - override /tutor: mountaincar_energy
env:
  id: MountainCar-v0
  steps: 200             # N: MountainCar-v0's own limit
  goal_return: -110.0    # goal condition: gymnasium's reward threshold for MountainCar-v0
  dqn:                   # rl-baselines3-zoo hyperparams/dqn.yml, MountainCar-v0 (net, lr, batch, buffer, gamma, final eps);
    net_arch: [256, 256] # trained as A.1 does: a minibatch every step, target copied every episode, constant eps
    learning_rate: 0.004
    gamma: 0.98
    epsilon: 0.07
    buffer_size: 10000
    batch_size: 128
omega: 0.1               # ours: CT-DQN's tutor probability (the thesis's largest deep omega)
sessions: 5
episodes: 300
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      algo: dqn,ctdqn,tutor,random
