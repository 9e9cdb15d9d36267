"""CT-DQN on stable-baselines3: the tutor's share, evaluation without the tutor, the lander's
tutor, determinism."""

import numpy as np
import pytest
from conftest import conf_tutor, pendulum_scenario, scenario
from gymnasium.utils.env_checker import check_env

from ctrl_bench.agents.ctdqn import CTDQN, EpisodeRecorder
from ctrl_bench.agents.tabular import SRC_TUTOR
from ctrl_bench.scenarios import lunar, pendulum

SMALL = dict(
    learning_starts=0,
    buffer_size=1000,
    batch_size=8,
    train_freq=4,
    exploration_initial_eps=0.1,
    exploration_final_eps=0.1,
    policy_kwargs={"net_arch": [8]},
    device="cpu",
)


def _deep_pendulum(steps=100):
    return pendulum_scenario(reward="gym").make_deep_env(steps)


def _tutor_steps(omega, steps, seed=0):
    env = _deep_pendulum()
    tutor = pendulum.PolePlacementTutor([5.83, 1.83])
    model = CTDQN("MlpPolicy", env, tutor=tutor, omega=omega, seed=seed, **SMALL)
    rec = EpisodeRecorder(steps // 100)
    model.learn(total_timesteps=steps, callback=rec)
    return rec.out[:, 3 + SRC_TUTOR].sum(), rec.out[:, 1].sum()


def test_tutor_share_is_omega_within_binomial_bounds():
    n_tutor, n = _tutor_steps(0.5, 3000)
    assert n == 3000
    assert abs(n_tutor / n - 0.5) < 4 * np.sqrt(0.25 / n)


def test_omega_zero_never_calls_the_tutor():
    def tutor(obs):
        raise AssertionError("the tutor was called with omega = 0")

    model = CTDQN("MlpPolicy", _deep_pendulum(), tutor=tutor, omega=0.0, seed=0, **SMALL)
    rec = EpisodeRecorder(5)
    model.learn(total_timesteps=500, callback=rec)
    assert rec.out[:, 3 + SRC_TUTOR].sum() == 0


def test_the_tutor_never_acts_in_deterministic_predict():
    calls = []
    model = CTDQN(
        "MlpPolicy",
        _deep_pendulum(),
        tutor=lambda o: calls.append(o) or 0,
        omega=1.0,
        seed=0,
        **SMALL,
    )
    env = _deep_pendulum()
    obs, _ = env.reset(seed=1)
    for _ in range(200):
        action, _ = model.predict(obs, deterministic=True)
        obs, *_ = env.step(action)
    assert calls == []
    q = model.q_net(model.q_net.obs_to_tensor(obs)[0]).argmax().item()
    assert model.predict(obs, deterministic=True)[0] == q  # the greedy action (3.6)


def test_a_tutor_is_required_for_omega_above_zero():
    with pytest.raises(ValueError, match="tutor"):
        CTDQN("MlpPolicy", _deep_pendulum(), omega=0.1, **SMALL)


def test_lunar_tutor_follows_the_thruster_mapping():
    t = conf_tutor("lunar")
    obs = lambda x, y, vx, vy: np.array([x, y, vx, vy, 0, 0, 0, 0], dtype=np.float32)  # noqa: E731
    # falling fast above the pad: v_y = -(470 y + 474.7 v_y) > 0 dominates -> main engine
    assert t(obs(0.0, 0.1, 0.0, -0.5)) == lunar.MAIN
    # left of the pad, at rest: v_x = -470 x > 0 -> move right
    assert t(obs(-0.5, 0.0, 0.0, 0.0)) == lunar.PUSH_RIGHT
    # right of the pad: v_x < 0 -> move left
    assert t(obs(0.5, 0.0, 0.0, 0.0)) == lunar.PUSH_LEFT
    # moving left fast near the centre: v_x = -474.7 v_x > 0 -> push right
    assert t(obs(0.01, 0.0, -0.5, 0.0)) == lunar.PUSH_RIGHT
    # high above the pad, at rest: v_y < 0 (go down): no engine
    assert t(obs(0.0, 1.0, 0.0, 0.0)) == lunar.NOOP
    # at the pad centre at rest: nothing to do
    assert t(obs(0.0, 0.0, 0.0, 0.0)) == lunar.NOOP
    np.testing.assert_allclose(
        t.control(obs(0.1, 0.2, 0.3, 0.4)), [-(470 * 0.1 + 474.7 * 0.3), -(470 * 0.2 + 474.7 * 0.4)]
    )


@pytest.mark.parametrize("action,sign", [(lunar.PUSH_LEFT, -1), (lunar.PUSH_RIGHT, 1)])
def test_side_engines_push_the_way_the_tutor_assumes(action, sign):
    env = scenario("lunar").make_deep_env(1000)
    env.reset(seed=0)
    env.unwrapped.lander.linearVelocity = (0.0, 0.0)
    for leg in env.unwrapped.legs:
        leg.linearVelocity = (0.0, 0.0)
    for _ in range(15):
        obs, *_ = env.step(action)
    assert np.sign(obs[2]) == sign


def test_lunar_tutor_stabilises_its_own_model():
    t = conf_tutor("lunar")
    closed = t.A - t.B @ t.K  # chi_{k+1} = (A - B K) chi_k
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1


def test_lunar_env_reports_goal_and_landing():
    env = scenario("lunar").make_deep_env(1000)
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    done, info = False, {}
    while not done:
        _, _, term, trunc, info = env.step(lunar.NOOP)
        done = term or trunc
    assert "goal" in info and info["goal"] is False  # free fall crashes
    assert info["landed"] is False


def test_deep_pendulum_env_and_its_tutor():
    env = _deep_pendulum(steps=50)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs, [-1.0, 0.0, 0.0], atol=1e-6)  # hanging down, at rest
    tutor = pendulum.PolePlacementTutor([5.83, 1.83])
    assert pendulum.action_grid()[tutor(obs)] == -2.0  # saturated push, like the tabular tutor
    total = 0.0
    for _ in range(50):
        obs, r, term, trunc, info = env.step(12)  # zero torque
        total += r
    assert trunc and not term and info["goal"] is False
    assert total < 0
