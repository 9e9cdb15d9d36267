# @package _global_
# The study of Section 4.3.1: mpQL on the pendulum, S = 10 (the figure captions; the text also
# says 5), E = 1000, N = 1500, reward (3.9) plus the correction (4.5).
#   ctrl-bench run experiment=mpql out=runs/mpql
#   ctrl-bench plot 4.1 --runs runs/mpql; ctrl-bench plot 4.2 --runs runs/mpql
defaults:
  - override /env: pendulum
  - override /algo: mpql
sessions: 10
episodes: 1000
steps: 1500
