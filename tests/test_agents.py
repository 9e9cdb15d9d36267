"""The switching rules and the Q-update of the tabular core (eq. 5.1-5.10)."""

import numpy as np
import pytest

from ctrl_bench.agents import tabular as tab


def _shares(rule, q_row, n, epsilon=0.05, epsilon_c=0.05, beta=1.0, sigma=0.0, seed=0):
    rng = np.random.default_rng(seed)
    counts = np.zeros(tab.N_SOURCES)
    for _ in range(n):
        _, src = tab.select(rule, q_row, epsilon, epsilon_c, beta, sigma, rng)
        counts[src] += 1
    return counts / n


@pytest.mark.parametrize("omega", [0.01, 0.1, 0.5])
def test_pctql_tutor_share_is_omega(omega):
    n, eps_c = 20000, 0.05
    beta = tab.pctql_beta(omega, eps_c)
    share = _shares(tab.PCTQL, np.zeros(25), n, epsilon_c=eps_c, beta=beta)
    sd = np.sqrt(omega * (1 - omega) / n)
    assert abs(share[tab.SRC_TUTOR] - omega) < 4 * sd  # binomial bounds
    # random actions: beta * eps_rl + (1 - beta) * eps_c, eq. (5.10)
    p_rand = beta * 0.05 + (1 - beta) * eps_c
    rand = share[tab.SRC_RANDOM] + share[tab.SRC_TUTOR_RANDOM]
    assert abs(rand - p_rand) < 4 * np.sqrt(p_rand * (1 - p_rand) / n)


def test_pctql_beta_rejects_unreachable_omega():
    assert tab.pctql_beta(0.0, 0.05) == 1.0
    with pytest.raises(ValueError, match="omega"):
        tab.pctql_beta(0.99, 0.05)


def test_ctql_hands_over_to_rl_where_q_is_positive():
    # max_u Q <= 0: the tutor policy acts (or its random action, w.p. eps_c)
    share = _shares(tab.CTQL, np.zeros(5), 5000, epsilon_c=0.0)
    assert share[tab.SRC_TUTOR] == 1.0
    share = _shares(tab.CTQL, np.array([-1.0, 0.0, -2.0]), 5000, epsilon_c=0.0)
    assert share[tab.SRC_TUTOR] == 1.0
    # max_u Q > 0: epsilon-greedy on Q, the tutor never acts
    share = _shares(tab.CTQL, np.array([-1.0, 0.5, -2.0]), 5000, epsilon=0.1)
    assert share[tab.SRC_TUTOR] == 0.0
    assert share[tab.SRC_RANDOM] == pytest.approx(0.1, abs=0.02)


def test_ql_never_asks_the_tutor_and_greedy_is_argmax():
    share = _shares(tab.QL, np.zeros(5), 5000, epsilon=0.2)
    assert share[tab.SRC_TUTOR] == 0.0
    assert share[tab.SRC_RANDOM] == pytest.approx(0.2, abs=0.03)
    rng = np.random.default_rng(0)
    a, src = tab.select(tab.GREEDY, np.array([0.0, 3.0, 1.0]), 0.5, 0.5, 0.5, 0.0, rng)
    assert (a, src) == (1, tab.SRC_EXPLOIT)
    a, src = tab.select(tab.TUTOR, np.zeros(3), 0.5, 0.5, 0.5, 0.0, rng)
    assert (a, src) == (tab.ASK_TUTOR, tab.SRC_TUTOR)


def test_random_actions_are_uniform():
    rng = np.random.default_rng(1)
    draws = np.array([tab.random_action(25, rng) for _ in range(25000)])
    assert draws.min() == 0 and draws.max() == 24
    counts = np.bincount(draws, minlength=25)
    assert np.all(np.abs(counts - 1000) < 5 * np.sqrt(1000))


def test_q_update_eq_5_4():
    Q = np.zeros((3, 2))
    Q[2] = [1.0, 4.0]
    Q[0, 1] = 2.0
    v = tab.q_update(Q, 0, 1, 1.5, 2, 0.8, 0.9)
    assert v == pytest.approx(0.2 * 2.0 + 0.8 * (1.5 + 0.9 * 4.0))
    assert Q[0, 1] == v and Q[0, 0] == 0.0


def test_mpql_explores_below_sigma_and_exploits_above():
    # max_u Q <= sigma: epsilon-greedy exploration (Algorithm 1)
    share = _shares(tab.MPQL, np.array([5.0, 10.0]), 5000, epsilon=0.2, sigma=10.0)
    assert share[tab.SRC_EXPLOIT] == 0.0 and share[tab.SRC_TUTOR] == 0.0
    assert share[tab.SRC_RANDOM] == pytest.approx(0.2, abs=0.03)
    # max_u Q > sigma: the greedy action, no random draw
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    a, src = tab.select(tab.MPQL, np.array([5.0, 10.5]), 0.2, 0.0, 1.0, 10.0, rng)
    assert (a, src) == (1, tab.SRC_EXPLOIT)
    assert rng.bit_generator.state == state


def test_evaluation_params_are_greedy_without_learning():
    agent = tab.AgentParams(tab.CTQL, 0.8, 0.99, 0.05, 0.05, 1.0, 0.0)
    ev = agent.evaluation()
    assert ev.rule == tab.GREEDY and ev.alpha == 0.0 and ev.epsilon == 0.0
    assert tab.AgentParams(tab.TUTOR, 0.8, 0.99, 0, 0, 1, 0).evaluation().rule == tab.TUTOR
