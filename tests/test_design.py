"""Proposition 4.2.2 / Corollary 4.2.3: the reward-design helper and its refusals."""

import math

import numpy as np
import pytest
from conftest import pendulum_scenario

from ctrl_bench.design import (
    DesignError,
    c_exit_bound,
    c_in_bound,
    correction,
    minimal_performance_design,
)

# Section 4.3.1: reward (3.9), d_bar = 0.6, gamma = 0.99, k_s = 500, k_p = 1000, sigma = 1000
BOUNDS = pendulum_scenario(reward="gym").reward_bounds(0.6)
THESIS = dict(BOUNDS, gamma=0.99, k_s=500, k_p=1000, sigma=1000.0)


def test_bounds_of_reward_3_9():
    assert BOUNDS["U_out"] == pytest.approx(-0.036)
    assert BOUNDS["U_in"] == 0.0
    assert BOUNDS["L_in"] == pytest.approx(-(math.pi**2 + 6.4 + 0.004))
    with pytest.raises(DesignError, match="reward"):
        pendulum_scenario(reward="prize").reward_bounds(0.6)


def test_thesis_design_satisfies_every_hypothesis():
    d = minimal_performance_design(**THESIS)
    g = d.gamma
    assert d.sigma >= d.U_out / (1 - g)  # (4.7)
    assert d.c_in >= d.U_out - d.L_in  # (4.6)
    assert d.c_in > 0 > d.c_exit  # (4.5)
    assert d.c_in == pytest.approx(c_in_bound(d.U_out, d.U_in, g, d.k_s, d.sigma))  # (4.8)
    assert d.c_exit == pytest.approx(c_exit_bound(d.U_in, d.c_in, g, d.k_p, d.sigma))  # (4.9)
    # the formulas of 4.3.1, written out
    c_in = -d.U_in - d.U_out * (1 - g**500) / g**500 + d.sigma * (1 - g) / g**500
    c_exit = -((d.U_in + c_in) * (1 - g**1001 + g**1000) / (1 - g) + d.sigma) / g**999
    assert (d.c_in, d.c_exit) == (pytest.approx(c_in), pytest.approx(c_exit))
    assert d.c_in > d.sigma * (1 - g) - d.U_in  # not in Corollary 4.2.3's useless range
    assert set(d.as_dict()) == {
        "U_out",
        "U_in",
        "L_in",
        "gamma",
        "k_s",
        "k_p",
        "sigma",
        "c_in",
        "c_exit",
    }


def _discounted(rewards, gamma):
    return float(np.sum(rewards * gamma ** np.arange(rewards.size)))


def test_worst_trajectories_outside_the_reference_set_return_at_most_sigma():
    """The three cases of the proof, with the best base reward each case allows."""
    d = minimal_performance_design(**THESIS)
    g, H = d.gamma, 20000  # gamma^H ~ 1e-87: the tail is negligible
    tol = 1e-9 * abs(d.c_exit)
    # case 1: never in G
    assert _discounted(np.full(H, d.U_out), g) <= d.sigma
    # case 2: enters G at k_s + 1 and never leaves
    r = np.full(H, d.U_out)
    r[d.k_s :] = d.U_in + d.c_in  # rewards r_1..r_H sit at indices 0..H-1
    assert _discounted(r, g) <= d.sigma + tol
    # case 3: in G from k = 1, leaves at k_p, back at k_p + 1
    r = np.full(H, d.U_in + d.c_in)
    r[d.k_p - 1] = d.c_exit + d.U_out
    assert _discounted(r, g) <= d.sigma + tol
    # and the guarantee is not vacuous: staying in G from k = 1 returns more than sigma
    assert _discounted(np.full(H, d.L_in + d.c_in), g) > d.sigma


def test_refusals():
    with pytest.raises(DesignError, match=r"\(4\.7\)"):
        minimal_performance_design(**{**THESIS, "sigma": -10.0})
    with pytest.raises(DesignError, match="Corollary 4.2.3"):
        minimal_performance_design(**THESIS, c_in=THESIS["sigma"] * 0.01)
    with pytest.raises(DesignError, match=r"\(4\.8\)"):
        minimal_performance_design(**THESIS, c_in=1e9)
    with pytest.raises(DesignError, match=r"\(4\.6\)"):
        minimal_performance_design(U_out=-1, U_in=0, L_in=-100, gamma=0.9, k_s=1, k_p=5, sigma=0.0)
    with pytest.raises(DesignError, match=r"\(4\.9\)"):
        minimal_performance_design(**THESIS, c_exit=-1.0)
    with pytest.raises(DesignError, match="gamma"):
        minimal_performance_design(**{**THESIS, "gamma": 1.0})
    with pytest.raises(DesignError, match="k_p"):
        minimal_performance_design(**{**THESIS, "k_p": 0})
    # a c_in strictly inside the admissible range is accepted
    d = minimal_performance_design(**THESIS, c_in=100.0)
    assert d.c_in == 100.0 and d.c_exit < 0


def test_correction_term_eq_4_5():
    assert correction(False, True, 3.0, -7.0) == 3.0
    assert correction(True, True, 3.0, -7.0) == 3.0
    assert correction(True, False, 3.0, -7.0) == -7.0
    assert correction(False, False, 3.0, -7.0) == 0.0
