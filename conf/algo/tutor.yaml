# The tutor policy g(x) alone, no learning (a baseline).
_target_: ctrl_bench.agents.catalog.TUTOR  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: tutor
alpha: 0.8
gamma: 0.99
epsilon: 0.0
epsilon_c: 0.0
