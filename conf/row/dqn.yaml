# @package _global_
# Thesis table row: DQN.
defaults:
  - override /algo: dqn
