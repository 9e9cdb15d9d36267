# @package _global_
# Tables 5.7 and 5.8: DQN and CT-DQN on the lunar lander, S = 3, E = 1000, N = 1000; control
# metrics of the greedy policy after 500 episodes (env.dqn.snapshot_episode). Hours of CPU:
# each (row, session) is a job, so a sweep over session=0,1,2 spreads them over workers, and
# rerunning the same command resumes.
#   ctrl-bench run experiment=table5_7 out=runs/table5_7
#   ctrl-bench table 5.7 --runs runs/table5_7 --paper
defaults:
  - override /env: lunar
  - override /algo: dqn
sessions: 3
episodes: 1000
steps: 1000
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      row: dqn,ctdqn_0.01,ctdqn_0.05,ctdqn_0.1
