# @package _global_
# A small but real Table 5.1: QL, CTQL and pCTQL (omega = 0.01), 5 sessions x 5000 episodes.
#   ctrl-bench run experiment=demo out=runs/demo && ctrl-bench table 5.1 --runs runs/demo --paper
defaults:
  - override /env: pendulum
env:
  reward: prize
sessions: 5
episodes: 5000
steps: 400
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      row: ql,ctql,pctql_0.01
