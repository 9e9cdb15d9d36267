# @package _global_
# Thesis table row: QL.
defaults:
  - override /algo: ql
