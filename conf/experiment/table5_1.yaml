# @package _global_
# Table 5.1 (and Table 5.3 from the same runs): reward (3.8), every row, at the thesis's scale.
#   ctrl-bench run experiment=table5_1 out=runs/table5_1
#   ctrl-bench table 5.1 --runs runs/table5_1 --paper
defaults:
  - override /env: pendulum
env:
  reward: prize
sessions: 10
episodes: 10000
steps: 400
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      row: ql,ctql,pctql_0.001,pctql_0.005,pctql_0.01,pctql_0.05,pctql_0.1
