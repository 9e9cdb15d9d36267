"""Definitions 3.2.1 and 3.2.2 on hand-made sequences."""

import numpy as np
import pytest

from ctrl_bench import metrics


def test_terminal_episode_needs_eleven_consecutive_goals():
    assert metrics.terminal_episode([1] * 11) == 11
    assert metrics.terminal_episode([1] * 10) is None  # N.A.
    assert metrics.terminal_episode([0] * 50) is None
    # a break resets the streak: goals on 3..13 -> E_t = 13
    goal = [0, 0] + [1] * 5 + [0] + [1] * 11 + [0, 1]
    assert metrics.terminal_episode(goal) == 19
    assert metrics.terminal_episode([0, 1, 1] + [1] * 10) == 12


def test_average_return_after_terminal_episode_is_a_mean():
    returns = np.arange(1.0, 21.0)  # episode e has return e
    goal = [0] * 4 + [1] * 16  # goals from episode 5: E_t = 15
    m = metrics.learning_metrics(returns, goal)
    assert m["E_t"] == 15
    assert m["J_avg"] == pytest.approx(10.5)
    assert m["J_avg_t"] == pytest.approx(np.mean(np.arange(15.0, 21.0)))  # episodes 15..20
    none = metrics.learning_metrics(returns, [0] * 20)
    assert none["E_t"] is None and none["J_avg_t"] is None and none["J_avg"] == pytest.approx(10.5)


def test_settling_step_and_steady_state_error():
    errors = np.array([3.0, 2.0, 0.5, 0.8, 0.4, 0.2, 0.1, 0.1])
    assert metrics.settling_step(errors, 0.6) == 4  # 0.8 at k = 3 is the last excursion
    assert metrics.steady_state_error(errors, 4) == pytest.approx(np.mean([0.4, 0.2, 0.1, 0.1]))
    assert metrics.settling_step(np.array([0.1, 0.2]), 0.6) == 0
    assert metrics.settling_step(np.array([0.1, 0.7]), 0.6) is None  # ends outside: N.A.
    c = metrics.control_metrics(np.array([1.0, 1.0]), 0.6, -3.0)
    assert c == {"k_s": None, "e_s": None, "J_greedy": -3.0}
