"""The tutored-exploration mixin on SAC, TD3 and QR-DQN: the tutor's share of actions, no tutor
at omega = 0 or in greedy prediction, the untutored class unchanged, Box actions clipped, the
continuous tutors, determinism, and the Python API's README example."""

import copy
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import conf_tutor, pendulum_scenario, scenario
from stable_baselines3 import SAC

from ctrl_bench import CTQRDQN, CTSAC, CTTD3, EpisodeRecorder, cli
from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR
from ctrl_bench.run.records import SOURCES
from ctrl_bench.scenarios import lunar, pendulum

ACTOR_CRITIC = dict(learning_starts=0, buffer_size=2000, batch_size=16, train_freq=8,
                    policy_kwargs={"net_arch": [16]}, device="cpu")  # fmt: skip
QUANTILE = dict(learning_starts=0, buffer_size=2000, batch_size=8, train_freq=8,
                exploration_initial_eps=0.1, exploration_final_eps=0.1,
                policy_kwargs={"net_arch": [16], "n_quantiles": 5}, device="cpu")  # fmt: skip
K = [5.83, 1.83]


def _make(name, omega, tutor=None, seed=0, steps=100):
    """(model, env) of a tutored class on the deep pendulum: continuous torque for SAC and TD3,
    the 25 torques for QR-DQN."""
    if name == "qrdqn":
        env = pendulum_scenario(reward="gym").make_deep_env(steps)
        tutor = tutor or pendulum.PolePlacementTutor(K)
        kw = copy.deepcopy(QUANTILE)
        return CTQRDQN("MlpPolicy", env, tutor=tutor, omega=omega, seed=seed, **kw), env
    env = pendulum_scenario(reward="gym", continuous=True).make_deep_env(steps)
    tutor = tutor or pendulum.SaturatedFeedbackTutor(K)
    cls = CTSAC if name == "sac" else CTTD3
    kw = copy.deepcopy(ACTOR_CRITIC)  # SAC adds to its policy_kwargs in place
    return cls("MlpPolicy", env, tutor=tutor, omega=omega, seed=seed, **kw), env


ALGOS = ["sac", "td3", "qrdqn"]


def _shares(model, steps):
    rec = EpisodeRecorder(steps // 100)
    model.learn(total_timesteps=steps, callback=rec)
    return rec.out[:, SOURCES : SOURCES + 3].sum(axis=0), rec.out[:, 1].sum()


@pytest.mark.parametrize("name", ALGOS)
def test_tutor_share_is_omega_within_binomial_bounds(name):
    counts, n = _shares(_make(name, 0.3)[0], 2000)
    assert n == 2000 and counts.sum() == n
    assert abs(counts[SRC_TUTOR] / n - 0.3) < 4 * np.sqrt(0.3 * 0.7 / n)


@pytest.mark.parametrize("name", ALGOS)
def test_omega_zero_never_calls_the_tutor(name):
    def tutor(obs):
        raise AssertionError("the tutor was called with omega = 0")

    counts, n = _shares(_make(name, 0.0, tutor=tutor)[0], 300)
    assert counts[SRC_TUTOR] == 0 and n == 300
    if name == "qrdqn":  # epsilon-greedy: both of its own sources occur
        assert counts[SRC_RANDOM] > 0 and counts[SRC_GREEDY] > 0


@pytest.mark.parametrize("name", ALGOS)
def test_the_tutor_never_acts_in_deterministic_predict(name):
    calls = []

    def tutor(obs):
        calls.append(obs)
        return 0 if name == "qrdqn" else np.zeros(1, np.float32)

    model, env = _make(name, 1.0, tutor=tutor)
    model.learn(60)  # omega = 1: the tutor chose every training action
    assert len(calls) >= 60  # whole rollouts of train_freq steps
    calls.clear()
    obs, _ = env.reset(seed=1)
    first = model.predict(obs, deterministic=True)[0]
    for _ in range(100):
        action, _ = model.predict(obs, deterministic=True)
        obs, *_ = env.step(action)
    assert calls == []
    np.testing.assert_array_equal(model.predict(env.reset(seed=1)[0], deterministic=True)[0], first)


@pytest.mark.parametrize("name", ALGOS)
def test_omega_zero_is_the_untutored_algorithm(name):
    """Each tutored class with omega = 0 trains its algorithm itself: same seed, the same
    weights after training."""
    from sb3_contrib import QRDQN
    from stable_baselines3 import TD3

    stock = {"sac": SAC, "td3": TD3, "qrdqn": QRDQN}[name]
    model, _ = _make(name, 0.0, seed=3)
    model.learn(400)
    kw = copy.deepcopy(QUANTILE if name == "qrdqn" else ACTOR_CRITIC)
    other = pendulum_scenario(reward="gym", continuous=name != "qrdqn").make_deep_env(100)
    ref = stock("MlpPolicy", other, seed=3, **kw).learn(400)
    for p, q in zip(model.policy.parameters(), ref.policy.parameters(), strict=True):
        assert np.array_equal(p.detach().numpy(), q.detach().numpy())


def test_a_box_tutor_is_clipped_to_the_space_and_scaled_for_the_buffer():
    model, env = _make("sac", 1.0, tutor=lambda obs: np.array([7.0]))
    model.learn(50)
    torques = model.replay_buffer.actions[:50, 0, 0]
    np.testing.assert_allclose(torques, 1.0)  # the buffer holds [-1, 1]: u = +2 N m, the limit
    model, env = _make("td3", 1.0, tutor=lambda obs: -3.0)  # a scalar tutor fits (1,) too
    model.learn(50)
    np.testing.assert_allclose(model.replay_buffer.actions[:50, 0, 0], -1.0)


def test_the_saturated_pendulum_tutor_stabilises_its_model_inside_the_torque_limit():
    tutor = pendulum.SaturatedFeedbackTutor(K)
    closed = tutor.A - tutor.B @ tutor.K[None, :]
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1  # eq. (5.16)'s gain on Pendulum-v1
    rng = np.random.default_rng(0)
    for th, thd in rng.uniform([-np.pi, -8], [np.pi, 8], size=(500, 2)):
        u = tutor(np.array([np.cos(th), np.sin(th), thd], np.float32))
        assert u.shape == (1,) and -2.0 <= u[0] <= 2.0
        assert np.isclose(u[0], np.clip(-(K[0] * th + K[1] * thd), -2, 2), atol=1e-5)
    # the linearised model is the env's step near the upright
    env = pendulum_scenario(reward="gym", continuous=True).make_deep_env(5)
    env.reset(seed=0)
    env.unwrapped.state = np.array([0.01, -0.02])
    env.step(np.array([0.3], np.float32))
    x = tutor.A @ [0.01, -0.02] + tutor.B[:, 0] * 0.3
    np.testing.assert_allclose(env.unwrapped.state, x, rtol=1e-3, atol=1e-6)


def test_the_throttle_tutor_stabilises_its_model_inside_the_throttle_box():
    tutor = conf_tutor("lunar_continuous")
    assert np.max(np.abs(np.linalg.eigvals(tutor.A - tutor.B @ tutor.K))) < 1
    rng = np.random.default_rng(1)
    for obs in rng.uniform(-2, 2, size=(500, 8)):
        a = tutor(obs.astype(np.float32))
        assert a.shape == (2,) and np.all(np.abs(a) <= 1.0)
    # falling fast above the pad: the main engine; drifting right of it: pushed back left (-x)
    main, lateral = tutor(np.array([0.0, 0.1, 0.0, -1.0, 0, 0, 0, 0], np.float32))
    assert main > 0 and lateral == 0
    main, lateral = tutor(np.array([1.0, 1.0, 0.5, 0.0, 0, 0, 0, 0], np.float32))
    assert lateral < -0.5 and main < 0  # high up, not falling: no main engine
    env = scenario("lunar_continuous").make_deep_env(50)
    assert env.action_space.contains(tutor(env.reset(seed=0)[0]))


def test_the_heuristic_tutor_is_gymnasiums_controller():
    for continuous in (False, True):
        env = scenario("lunar_continuous" if continuous else "lunar").make_deep_env(1000)
        tutor = lunar.HeuristicTutor(continuous=continuous)
        obs, _ = env.reset(seed=2)
        ret = 0.0
        for _ in range(1000):
            a = tutor(obs)
            assert env.action_space.contains(a)
            obs, r, terminated, truncated, info = env.step(a)
            ret += r
            if terminated or truncated:
                break
        assert info["landed"] and ret > 200  # it lands on this ground


@pytest.mark.parametrize(
    "args",
    [
        ["env=pendulum_continuous", "algo=ctsac", "steps=40"],
        ["env=lunar_continuous", "algo=cttd3", "steps=40", "algo.learning_starts=20"],
        ["env=lunar", "algo=ctqrdqn", "steps=40", "algo.kwargs.policy_kwargs.n_quantiles=5"],
    ],
)
def test_same_seed_same_records(args, tmp_path):
    tiny = ["omega=0.3", "sessions=1", "episodes=3", "jobs=1", "algo.net_arch=[16]",
            "algo.buffer_size=500", "algo.batch_size=8", "seed=4"]  # fmt: skip
    for out in ("a", "b"):
        cli.main(["run", *args, *tiny, f"out={tmp_path / out}"])
    for f in ("episodes.csv", "control.csv", "greedy.csv"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    episodes = pd.read_csv(tmp_path / "a" / "episodes.csv")
    assert episodes["tutor_share"].sum() > 0


def test_a_model_loads_without_an_env(tmp_path):
    model, _ = _make("sac", 0.5)
    model.save(tmp_path / "m.zip")
    loaded = CTSAC.load(tmp_path / "m.zip")  # SB3 sets no n_envs without an env
    assert loaded.omega == 0.5


def test_the_docs_python_example_runs():
    """The docs' example of the Python API (a user's own env and tutor), as printed."""
    page = (Path(__file__).resolve().parents[1] / "docs" / "extending.md").read_text()
    block = re.search(r"<!-- python-api-example -->\s*```python\n(.*?)```", page, re.S)
    assert block, "docs/extending.md: no python-api-example block"
    scope: dict = {}
    exec(compile(block.group(1), "extending.md", "exec"), scope)  # noqa: S102 - our own docs
    share = scope["share"]
    assert 0.0 < share < 0.5  # omega = 0.2 of the steps after the warm-up
