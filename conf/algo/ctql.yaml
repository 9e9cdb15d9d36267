# Control-tutored Q-learning: the tutor acts while max_u Q(x,u) <= 0, Q0 = 0 (eq. 5.8).
# Same learning parameters as QL.
_target_: ctrl_bench.agents.catalog.CTQL  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: ctql
alpha: 0.8             # learning rate (4.3.1)
gamma: 0.99            # discount factor (4.3.1)
epsilon: 0.05          # epsilon^rl (4.3.1)
epsilon_c: 0.05        # epsilon^c (5.2): not stated in the thesis; chosen equal to epsilon^rl
