# @package _global_
# Tables 5.9 and 5.10: DQN and CT-DQN (omega = 0.05) on car racing from pixels, S = 2, E = 500,
# N = 1000; control metric of the greedy policy after 250 episodes on 30 fixed tracks. About 40
# CPU-hours here (9-11 h a session, two sharing 2 cores): each (row, session) is a job,
# checkpointed every env.checkpoint_every episodes; rerunning the same command resumes (sessions,
# then checkpoints; results/carry_checkpoints.py carries checkpoints between machines).
#   ctrl-bench run experiment=table5_9 out=runs/table5_9
#   ctrl-bench table 5.9 --runs runs/table5_9 --paper
defaults:
  - override /env: carracing
  - override /algo: dqn
sessions: 2
episodes: 500
steps: 1000
hydra:
  mode: MULTIRUN
  sweeper:
    params:  # session first: two workers train session 0 of both rows, then session 1
      session: 0,1
      row: dqn,ctdqn_0.05
