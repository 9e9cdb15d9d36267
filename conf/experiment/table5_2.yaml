# @package _global_
# Table 5.2 (and Table 5.4 from the same runs): reward (3.9), every row, at the thesis's scale.
#   ctrl-bench run experiment=table5_2 out=runs/table5_2
#   ctrl-bench table 5.2 --runs runs/table5_2 --paper
defaults:
  - override /env: pendulum
env:
  reward: gym
sessions: 10
episodes: 10000
steps: 400
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      row: ql,pctql_0.001,pctql_0.005,pctql_0.01,pctql_0.05,pctql_0.1
