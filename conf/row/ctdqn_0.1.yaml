# @package _global_
# Thesis table row: CT-DQN (omega = 0.1).
defaults:
  - override /algo: ctdqn
omega: 0.1
