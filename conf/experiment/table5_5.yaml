# @package _global_
# Tables 5.5 and 5.6: DQN and CT-DQN on the pendulum, reward (3.9), S = 3, E = 100, N = 400;
# control metrics of the greedy policy after 50 episodes (env.dqn.snapshot_episode).
#   ctrl-bench run experiment=table5_5 out=runs/table5_5
#   ctrl-bench table 5.5 --runs runs/table5_5 --paper
defaults:
  - override /env: pendulum
  - override /algo: dqn
env:
  reward: gym
sessions: 3
episodes: 100
steps: 400
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      row: dqn,ctdqn_0.01,ctdqn_0.05,ctdqn_0.1
