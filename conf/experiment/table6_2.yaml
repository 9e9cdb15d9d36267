# @package _global_
# Table 6.2 and Figures 6.3-6.4: the three scenarios of Chapter 6 at 10,000 samples each
# (identified parameters, C_min of the thesis's text), split into 2 sessions per scenario:
#   ctrl-bench run experiment=table6_2 out=runs/table6_2
#   ctrl-bench table 6.2 --runs runs/table6_2 --paper
defaults:
  - override /env: epidemic
  - override /algo: tutor
sessions: 2
episodes: 1            # no episodes: each session is its share of the samples
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      tutor: epidemic_regional,epidemic_national,epidemic_lockdown
