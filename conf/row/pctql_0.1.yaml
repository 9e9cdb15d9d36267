# @package _global_
# Thesis table row: pCTQL (omega = 0.1).
defaults:
  - override /algo: pctql
omega: 0.1
