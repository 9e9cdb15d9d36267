"""One tabular Q-learning core for QL, CTQL, pCTQL (Chapter 5) and mpQL (Chapter 4).

The algorithms differ only in the rule that picks who acts at a step: for the tutored ones the
switching rule zeta of eq. (5.1) between the reinforcement-learning policy pi^rl
(epsilon-greedy on Q, eq. 5.3) and the control tutor pi^c (the tutor's action g(x), or a random
action with probability epsilon_c, eq. 5.2); for mpQL (Algorithm 1) the switch between
epsilon-greedy exploration and the greedy policy on max_u Q(x, u) > sigma.
Every function here is compiled with numba and works on plain arrays and an explicit
``np.random.Generator``; it is called as it is from the gymnasium-backed Python loop and from
the fused compiled loops of the fast engine, so both engines run the same algorithm and draw
the same random numbers in the same order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

# Switching rules (``rule`` argument).
QL = 0  # zeta always true: epsilon-greedy Q-learning
CTQL = 1  # zeta true iff max_u Q(x, u) > 0, eq. (5.8)
PCTQL = 2  # zeta true with probability beta, eq. (5.9)/(5.10)
TUTOR = 3  # the tutor's action g(x) alone, no learning
RANDOM = 4  # uniform random actions, no learning
GREEDY = 5  # the greedy policy (3.6), used for evaluation
MPQL = 6  # epsilon-greedy while max_u Q(x, u) <= sigma, greedy above it (Algorithm 1)

RULES = {"ql": QL, "ctql": CTQL, "pctql": PCTQL, "tutor": TUTOR, "random": RANDOM, "mpql": MPQL}
LEARNING_RULES = (QL, CTQL, PCTQL, MPQL)

# Who chose the action (``source`` return value); per-episode counts of each are recorded.
SRC_GREEDY = 0  # the epsilon-greedy exploration policy took the greedy action
SRC_RANDOM = 1  # the epsilon-greedy exploration policy took a random action
SRC_TUTOR = 2  # the tutor's action g(x)
SRC_TUTOR_RANDOM = 3  # the tutor policy's random action (probability epsilon_c)
SRC_EXPLOIT = 4  # the greedy policy outside exploration (mpQL above sigma, evaluation)
N_SOURCES = 5

# ``select`` returns this action index when the tutor's action g(x) is to be taken; the caller
# computes g(x) only then, so a step that does not use the tutor does not pay for it.
ASK_TUTOR = -1


class AgentParams(NamedTuple):
    """The learning rule's numbers, as the compiled loops take them."""

    rule: int
    alpha: float  # learning rate (5.4)
    gamma: float  # discount factor (5.4)
    epsilon: float  # epsilon^rl (5.3)
    epsilon_c: float  # epsilon^c (5.2)
    beta: float  # pCTQL's probability of zeta (5.9)
    sigma: float  # mpQL's threshold (Algorithm 1)

    def evaluation(self) -> AgentParams:
        """The same agent's final policy, no learning: greedy for learners (3.6)."""
        rule = GREEDY if self.rule in LEARNING_RULES else self.rule
        return self._replace(rule=rule, alpha=0.0, epsilon=0.0, epsilon_c=0.0)


def pctql_beta(omega: float, epsilon_c: float) -> float:
    """Probability beta of zeta in eq. (5.9) that gives tutor share omega = (1-beta)(1-eps_c).

    :param omega: probability that the tutor's action g(x) is taken, eq. (5.10)
    :param epsilon_c: probability of a random action inside the tutor policy, eq. (5.2)
    """
    if not 0.0 <= omega <= 1.0 - epsilon_c:
        raise ValueError(f"omega={omega} must lie in [0, 1 - epsilon_c] = [0, {1 - epsilon_c}]")
    return 1.0 - omega / (1.0 - epsilon_c)


@njit(cache=True)
def random_action(n_actions, rng):
    """A uniformly random action index, from one double so both engines draw alike."""
    a = int(rng.random() * n_actions)
    return a if a < n_actions else n_actions - 1


@njit(cache=True, inline="always")
def select(rule, q_row, epsilon, epsilon_c, beta, sigma, rng):
    """Pick who acts and, unless it is the tutor's g(x), which action (eq. 5.1-5.3, 5.8-5.10).

    :param rule: one of QL, CTQL, PCTQL, TUTOR, RANDOM, GREEDY, MPQL
    :param q_row: Q(x, .) for the current discrete state
    :param epsilon: epsilon^rl of the epsilon-greedy policy (5.3)
    :param epsilon_c: epsilon^c of the tutor policy (5.2)
    :param beta: probability that zeta is true in pCTQL (5.9)
    :param sigma: mpQL's threshold on max_u Q(x, u) (Algorithm 1)
    :param rng: the session's ``np.random.Generator``
    :return: (action index or ASK_TUTOR, source)
    """
    if rule == GREEDY:
        return np.argmax(q_row), SRC_EXPLOIT
    if rule == RANDOM:
        return random_action(q_row.shape[0], rng), SRC_RANDOM
    if rule == TUTOR:
        return ASK_TUTOR, SRC_TUTOR
    if rule == MPQL:
        # Algorithm 1 (which prints "argmax_u Q <= sigma": the max is meant)
        if np.max(q_row) > sigma:
            return np.argmax(q_row), SRC_EXPLOIT
        use_rl = True
    elif rule == QL:
        use_rl = True
    elif rule == CTQL:
        use_rl = np.max(q_row) > 0.0  # eq. (5.8)
    else:
        use_rl = rng.random() < beta  # eq. (5.9)
    if use_rl:
        if rng.random() < epsilon:  # eq. (5.3)
            return random_action(q_row.shape[0], rng), SRC_RANDOM
        return np.argmax(q_row), SRC_GREEDY
    if epsilon_c > 0.0 and rng.random() < epsilon_c:  # eq. (5.2)
        return random_action(q_row.shape[0], rng), SRC_TUTOR_RANDOM
    return ASK_TUTOR, SRC_TUTOR


@njit(cache=True, inline="always")
def q_update(Q, s, a, r, s_next, alpha, gamma):
    """The Q-learning update of eq. (5.4)-(5.5) on entry (s, a); returns the new value."""
    target = r + gamma * np.max(Q[s_next])
    value = (1.0 - alpha) * Q[s, a] + alpha * target
    Q[s, a] = value
    return value
