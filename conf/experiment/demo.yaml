# @package _global_
# A small but real Table 5.1: QL, CTQL and pCTQL (omega = 0.01), 4 sessions x 2000 episodes.
#   ctrl-bench run experiment=demo out=runs/demo && ctrl-bench table 5.1 --runs runs/demo --paper
defaults:
  - override /env: pendulum
env:
  reward: prize
sessions: 4
episodes: 2000
steps: 400
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      row: ql,ctql,pctql_0.01
