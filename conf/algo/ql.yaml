# Tabular Q-learning, epsilon-greedy (eq. 5.3, 5.4). alpha, gamma, epsilon: chapter 5 leaves them
# open; we use chapter 4's values for the same pendulum grid (4.3.1).
_target_: ctrl_bench.agents.catalog.QL  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: ql
alpha: 0.8             # learning rate (4.3.1)
gamma: 0.99            # discount factor (4.3.1)
epsilon: 0.05          # epsilon^rl (4.3.1)
epsilon_c: 0.05        # epsilon^c of the tutor policy (5.2); unused by QL
