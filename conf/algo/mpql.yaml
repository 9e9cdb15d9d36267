# @package _global_
# Minimal-performance Q-learning (Algorithm 1, Chapter 4): epsilon-greedy while
# max_u Q(x,u) <= sigma, greedy above; reward (3.9) plus the correction (4.5) on
# G = {x : ||x - x*|| < d_bar}, with c_in and c_exit from Proposition 4.2.2 (formulas of 4.3.1).
algo:
  _target_: ctrl_bench.agents.catalog.MPQL  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
  name: mpql
  alpha: 0.8           # learning rate (4.3.1)
  gamma: 0.99          # discount factor (4.3.1)
  epsilon: 0.05        # exploration policy: epsilon-greedy (4.3.1)
  epsilon_c: 0.0       # no tutor in mpQL
  d_bar: 0.6           # goal region radius: not stated in 4.3.1; the goal neighbourhood ||x|| < 0.6 of 3.3.1
  k_s: 500             # settling time requirement (4.3.1)
  k_p: 1000            # presence time requirement (4.3.1)
  sigma: 1000.0        # threshold on the return (4.3.1)
env:
  reward: gym          # the bounds (4.4) are derived for reward (3.9), as 4.3.1 does
