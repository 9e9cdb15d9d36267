# @package _global_
# Thesis table row: CTQL.
defaults:
  - override /algo: ctql
