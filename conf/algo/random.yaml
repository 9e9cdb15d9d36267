# Uniformly random actions, no learning (a baseline).
_target_: ctrl_bench.agents.catalog.RANDOM  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: random
alpha: 0.8
gamma: 0.99
epsilon: 0.0
epsilon_c: 0.0
