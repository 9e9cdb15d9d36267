# @package _global_
# Beyond the thesis: gymnasium's CartPole-v1 with an LQR tutor designed on the cart-pole
# linearised about the upright (ctrl_bench/tutors/cartpole.py). CT-DQN vs DQN vs the tutor
# alone vs random, S = 5 (results/beyond/cartpole/):
#   ctrl-bench run experiment=beyond_cartpole out=runs/beyond/cartpole
#   ctrl-bench table study --runs runs/beyond/cartpole
defaults:
  - override /env: gym
  - override /algo: dqn
  - override /tutor: cartpole_lqr
env:
  id: CartPole-v1
  steps: 500             # N: CartPole-v1's own limit
  goal_return: 475.0     # goal condition: gymnasium's reward threshold for CartPole-v1
  error: [2]             # the error signal: the pole's angle theta (0 upright)
  settle_radius: 0.05    # ours: k_s waits for |theta| < 0.05 rad (about 3 degrees) to hold
  dqn:                   # rl-baselines3-zoo hyperparams/dqn.yml, CartPole-v1 (net, lr, batch, buffer, gamma, final eps);
    net_arch: [256, 256] # trained as A.1 does: a minibatch every step, target copied every episode, constant eps
    learning_rate: 0.0023
    gamma: 0.99
    epsilon: 0.04
    buffer_size: 100000
    batch_size: 64
omega: 0.1               # ours: CT-DQN's tutor probability (the thesis's largest deep omega)
sessions: 5
episodes: 150
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      algo: dqn,ctdqn,tutor,random
