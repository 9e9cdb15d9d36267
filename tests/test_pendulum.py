"""The pendulum scenario against Section 3.3.1 / 5.4.2 and against gymnasium's Pendulum-v1."""

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import pendulum_scenario

from ctrl_bench.scenarios import pendulum as pend


def test_grids_sizes_and_values():
    th, thd, u = pend.theta_grid(), pend.theta_dot_grid(), pend.action_grid()
    # 8 + 7 + 5 values on [-pi, 0], mirrored with 0 shared
    assert th.size == 39 and thd.size == 37 and u.size == 25
    for g in (th, thd, u):
        assert np.all(np.diff(g) > 0)
        np.testing.assert_allclose(g, -g[::-1], atol=1e-15)
        assert np.count_nonzero(g == 0.0) == 1
    pi = math.pi
    np.testing.assert_allclose(th[:8], np.linspace(-pi, -pi / 9, 8))
    np.testing.assert_allclose(th[8:15], -pi / 9 + (pi / 9 - pi / 36) / 7 * np.arange(1, 8))
    np.testing.assert_allclose(th[15:20], -pi / 36 + pi / 36 / 5 * np.arange(1, 6))
    np.testing.assert_allclose(thd[:10], np.linspace(-8, -1, 10))
    np.testing.assert_allclose(thd[10:19], np.linspace(-1, 0, 10)[1:])
    np.testing.assert_allclose(u[:9], np.linspace(-2, -0.2, 9))
    np.testing.assert_allclose(u[9:13], [-0.15, -0.1, -0.05, 0.0])
    assert th[0] == -pi and th[-1] == pi and thd[-1] == 8 and u[-1] == 2


def test_state_index_is_nearest_grid_point():
    sc = pendulum_scenario()
    p = sc.params(pend.PolePlacementTutor([5.83, 1.83]))
    th, thd = pend.theta_grid(), pend.theta_dot_grid()
    rng = np.random.default_rng(0)
    for x1, x2 in zip(rng.uniform(-math.pi, math.pi, 500), rng.uniform(-8, 8, 500), strict=True):
        s = pend.state_index(x1, x2, p)
        i, j = divmod(int(s), thd.size)
        assert i == np.argmin(np.abs(th - x1)) and j == np.argmin(np.abs(thd - x2))
    assert sc.n_states == 39 * 37


def test_prize_reward_eq_3_8():
    r = pend.reward
    # d(x_prev) - d(x) with d = x1^2 + 0.1 x2^2, no prize outside ||x|| < 0.05
    assert r(0, 1.0, 2.0, 0.5, -1.0, 2.0, 5.0, 0.05) == pytest.approx((1 + 0.4) - (0.25 + 0.1))
    # inside the prize radius: + rho_bar
    assert r(0, 0.1, 0.0, 0.03, 0.03, 0.0, 5.0, 0.05) == pytest.approx(0.01 - 0.0009 - 0.00009 + 5)
    # on the radius: no prize (strict inequality of 5.6)
    assert r(0, 0.0, 0.0, 0.05, 0.0, 0.0, 5.0, 0.05) == pytest.approx(-0.0025)


def test_gym_reward_eq_3_9():
    r = pend.reward
    # -x1^2 - 0.1 x2^2 - 0.001 u^2 on the new state x_k and the action u_{k-1}
    assert r(1, 9.0, 9.0, 0.5, -2.0, 1.5, 5.0, 0.05) == pytest.approx(-0.25 - 0.4 - 0.00225)
    assert r(1, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 0.05) == 0.0


def test_tutor_projects_pole_placement_onto_actions():
    tutor = pend.PolePlacementTutor([5.83, 1.83])
    u = pend.action_grid()
    assert u[tutor([0.0, 0.0])] == 0.0
    # v = -(5.83 * 0.1 + 1.83 * 0.2) = -0.949 -> nearest torque -0.875 (grid step 0.225)
    assert tutor.control([0.1, 0.2]) == pytest.approx(-0.949)
    assert u[tutor([0.1, 0.2])] == pytest.approx(-0.875)
    # v = -5.83 * (-0.01) = 0.0583 -> nearest 0.05
    assert u[tutor([-0.01, 0.0])] == pytest.approx(0.05)
    # saturates at the grid's ends
    assert u[tutor([math.pi, 0.0])] == -2.0 and u[tutor([-1.0, -3.0])] == 2.0


def test_tutor_stabilises_upright_from_near_it():
    """Used alone, the tutor holds the pendulum near x* = 0 from a small deviation only.

    With |u| <= 2 against a gravity torque of 5 sin(theta) it is a local controller: from
    0.3 rad it settles into a small quantisation cycle, from 0.6 rad it falls (as 5.4.2 says).
    """
    tutor = pend.PolePlacementTutor([5.83, 1.83])
    u = pend.action_grid()

    def tail_error(th0):
        th, thd, errors = th0, 0.0, []
        for _ in range(200):
            th, thd = pend.pendulum_step(th, thd, u[tutor([pend.angle_normalize(th), thd])])
            errors.append(math.hypot(pend.angle_normalize(th), thd))
        return max(errors[-100:])

    assert tail_error(0.3) < 0.1
    assert tail_error(-0.3) < 0.1
    assert tail_error(0.6) > 1.0


def test_fast_dynamics_match_gymnasium_pendulum():
    """A few hundred random action sequences from random states: the states agree to 1e-6."""
    env = gym.make("Pendulum-v1", max_episode_steps=None).unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(42)
    worst = 0.0
    for _ in range(300):
        x = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-8, 8)])
        env.state = x.copy()
        th, thd = x
        for u in rng.uniform(-2.5, 2.5, 100):  # beyond the torque limit too (clipping)
            env.step(np.array([u]))
            th, thd = pend.pendulum_step(th, thd, u)
            worst = max(worst, abs(env.state[0] - th), abs(env.state[1] - thd))
    assert worst < 1e-6
