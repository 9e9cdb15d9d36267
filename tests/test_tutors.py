"""The scenario-independent tutors of :mod:`ctrl_bench.tutors`, each run alone on its env."""

import gymnasium as gym
import numpy as np
import pytest

from ctrl_bench.tutors.cartpole import LQRTutor
from ctrl_bench.tutors.mountaincar import EnergyPumpingTutor, energy


def rollout(env_id, tutor, seed):
    """Run the tutor alone for one episode: (return, steps, terminated, actions)."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    total, steps, actions = 0.0, 0, set()
    while True:
        action = tutor(obs)
        actions.add(action)
        assert type(action) is int
        obs, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        steps += 1
        if terminated or truncated:
            env.close()
            return total, steps, terminated, actions


# ---- LQRTutor ------------------------------------------------------------------------------


def test_lqr_gain_computed_in_constructor_and_stabilises_the_model():
    tutor = LQRTutor()
    assert tutor.A.shape == (4, 4) and tutor.B.shape == (4, 1)
    assert tutor.K.shape == (1, 4)
    rho = np.max(np.abs(np.linalg.eigvals(tutor.A - tutor.B @ tutor.K)))
    assert rho < 1.0
    np.testing.assert_allclose(
        np.sort_complex(tutor.E), np.sort_complex(np.linalg.eigvals(tutor.A - tutor.B @ tutor.K))
    )


def test_lqr_model_is_the_jacobian_of_gymnasiums_step():
    """Euler discretisation: A, B are gymnasium's one-step map differentiated at the upright."""
    tutor = LQRTutor()
    env = gym.make("CartPole-v1").unwrapped
    env.reset(seed=0)
    force_mag = env.force_mag

    def step(state, action):
        env.state = np.array(state, dtype=np.float64)
        env.step(action)
        return np.asarray(env.state, dtype=np.float64)

    # Pushing from the upright at rest: one step with F = +-force_mag is exactly B F (the
    # model is linear in F there), and a small tilt at F = +-force_mag averaged gives A.
    zero = np.zeros(4)
    db = (step(zero, 1) - step(zero, 0)) / (2 * force_mag)
    np.testing.assert_allclose(db, tutor.B[:, 0], rtol=1e-9, atol=1e-12)
    eps = 1e-6
    for i in range(4):
        e = np.eye(4)[i] * eps
        col = (step(e, 1) + step(e, 0) - step(-e, 1) - step(-e, 0)) / (4 * eps)
        np.testing.assert_allclose(col, tutor.A[:, i], rtol=1e-5, atol=1e-7)


def test_lqr_accepts_hydra_style_lists_and_floats():
    tutor = LQRTutor(Q=[1, 1, 10, 1], R=1)
    np.testing.assert_array_equal(np.diag(tutor.Q), [1.0, 1.0, 10.0, 1.0])
    assert tutor.R.shape == (1, 1) and tutor.R[0, 0] == 1.0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"Q": [1, 1, 10]}, "Q"),
        ({"Q": [1, 1, 10, 1, 1]}, "Q"),
        ({"Q": [1, -1, 10, 1]}, "Q"),
        ({"Q": [1, 1, float("nan"), 1]}, "Q"),
        ({"Q": "abcd"}, "Q"),
        ({"Q": [0, 1, 10, 1]}, "Q"),  # no weight on x: the cart mode stays marginal
        ({"R": 0.0}, "R"),
        ({"R": [0.1, 0.1]}, "R"),
        ({"tau": -0.02}, "tau"),
        ({"length": 0}, "length"),
    ],
)
def test_lqr_rejects_invalid_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        LQRTutor(**kwargs)


def test_lqr_tutor_alone_balances_cartpole():
    tutor = LQRTutor()
    returns, actions = [], set()
    for seed in range(5):
        ret, _, _, acts = rollout("CartPole-v1", tutor, seed)
        returns.append(ret)
        actions |= acts
    assert sum(r == 500.0 for r in returns) >= 4, returns
    assert actions <= {0, 1}


def test_lqr_action_is_the_sign_of_u():
    tutor = LQRTutor()
    # Pole leaning right: the cart must move right under it.
    obs = np.array([0.0, 0.0, 0.05, 0.0], dtype=np.float32)
    assert tutor.control(obs) > 0 and tutor(obs) == 1
    assert tutor.control(-obs) < 0 and tutor(-obs) == 0


# ---- EnergyPumpingTutor ---------------------------------------------------------------------


def test_energy_pumping_reaches_the_goal_on_every_seed():
    tutor = EnergyPumpingTutor()
    actions = set()
    for seed in range(10):
        _, steps, terminated, acts = rollout("MountainCar-v0", tutor, seed)
        assert terminated and steps <= 200, (seed, steps)
        actions |= acts
    assert actions <= {0, 1, 2}


def test_energy_pumping_pushes_along_the_velocity():
    tutor = EnergyPumpingTutor(v_eps=0.001)
    assert tutor(np.array([-0.5, 0.01], dtype=np.float32)) == 2
    assert tutor(np.array([-0.5, -0.01], dtype=np.float32)) == 0
    # In the dead band: toward the valley bottom.
    assert tutor(np.array([-0.4, 0.0005], dtype=np.float32)) == 0
    assert tutor(np.array([-0.6, -0.0005], dtype=np.float32)) == 2
    # Energy grows with height and speed.
    assert energy((0.5, 0.0)) > energy((-0.5, 0.0))
    assert energy((-0.5, 0.02)) > energy((-0.5, 0.0))


@pytest.mark.parametrize("kwargs", [{"v_eps": -0.1}, {"v_eps": 0.5}, {"x_split": 2.0}])
def test_energy_pumping_rejects_invalid_arguments(kwargs):
    (name,) = kwargs
    with pytest.raises(ValueError, match=name):
        EnergyPumpingTutor(**kwargs)


# ---- both -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "env_id, tutor, n_actions",
    [("CartPole-v1", LQRTutor(), 2), ("MountainCar-v0", EnergyPumpingTutor(), 3)],
)
def test_tutors_take_the_env_observation_as_is(env_id, tutor, n_actions):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float32
    action = tutor(obs)
    assert type(action) is int and env.action_space.contains(action)
    assert env.action_space.n == n_actions
    env.step(action)
    env.close()
