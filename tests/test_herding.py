"""The herding env of Section 3.4 and its tutor (5.11)-(5.15)."""

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import scenario
from gymnasium.utils.env_checker import check_env

import ctrl_bench  # noqa: F401  (registers ctrl_bench/Herding-v0)
from ctrl_bench.scenarios import herding as hd


def test_check_env_passes():
    env = gym.make("ctrl_bench/Herding-v0")
    check_env(env.unwrapped)
    assert env.spec.max_episode_steps == 2000


def test_seeded_rollout_is_reproducible():
    def rollout(seed):
        env = gym.make("ctrl_bench/Herding-v0")
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        traj, rewards = [obs], []
        for _ in range(300):
            obs, r, *_ = env.step(env.action_space.sample())
            traj.append(obs)
            rewards.append(r)
        return np.array(traj), np.array(rewards)

    a, b, c = rollout(3), rollout(3), rollout(4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_repulsion_inside_and_outside_rho_t():
    x_t = np.array([[1.0, 0.0]])
    # a herder at distance 2 < rho_t = 3: mu (x_t - x_h) / ||.||^3 = (2, 0) / 8
    f = hd.repulsion(x_t, np.array([[-1.0, 0.0]]), mu=1.0, rho_t=3.0)
    np.testing.assert_allclose(f, [[0.25, 0.0]])
    # at distance 4 > rho_t: no coupling (3.14)
    np.testing.assert_allclose(hd.repulsion(x_t, np.array([[-3.0, 0.0]]), 1.0, 3.0), [[0, 0]])
    # two herders add up; the push points away from each
    f = hd.repulsion(x_t, np.array([[0.0, 0.0], [1.0, 1.0]]), 1.0, 3.0)
    np.testing.assert_allclose(f, [[1.0, -1.0]])


def test_speed_caps():
    env = hd.HerdingEnv(beta_max=0.0)
    env.reset(seed=0)
    env.x_t = np.array([[10.0, 0.0]])
    env.x_h = np.array([[10.05, 0.0]])  # very close: the repulsion alone is 400 m/s
    v = env.target_velocity(env.x_t, env.x_h, np.zeros((1, 2)))
    assert np.linalg.norm(v) == pytest.approx(9.0)  # v_t_max (3.16)
    np.testing.assert_allclose(v[0] / np.linalg.norm(v[0]), [-1.0, 0.0])  # direction kept
    before = env.x_h.copy()
    env.step(np.array([[100.0, 100.0]], dtype=np.float32))
    step = np.linalg.norm(env.x_h - before) / env.dt
    assert step == pytest.approx(14.0)  # v_h_max (3.17)


def test_wander_is_redrawn_every_delta_t():
    env = hd.HerdingEnv(redraw_every=0.5, dt=0.05)
    env.reset(seed=1)
    w0 = env.wander.copy()
    for _ in range(9):
        env.step(np.zeros((1, 2), dtype=np.float32))
    np.testing.assert_array_equal(env.wander, w0)
    env.step(np.zeros((1, 2), dtype=np.float32))  # the 10th step: 0.5 s
    assert not np.array_equal(env.wander, w0)
    assert np.linalg.norm(env.wander) <= env.beta_max


def test_reward_terms():
    env = hd.HerdingEnv(k1=1.0, k2=0.0, k3=0.0)
    x_t, x_t2 = np.array([[10.0, 0.0]]), np.array([[9.0, 0.0]])
    x_h = np.array([[12.0, 0.0]])
    assert env.reward(x_t, x_h, x_t2, x_h) == pytest.approx(1.0)  # R1: 1 m closer
    env = hd.HerdingEnv(k1=0.0, k2=0.0, k3=1.0, k=1.0)
    assert env.reward(x_t, x_h, x_t, np.array([[0.0, 0.0]])) == pytest.approx(hd.sigmoid(5.0))
    assert hd.sigmoid(0.0) == 0.5 and 0 < hd.sigmoid(-50) < 1e-20


def test_episode_ends_when_the_target_is_in_the_goal():
    env = hd.HerdingEnv(beta_max=0.0, target_radius=5.05, herder_radius=30.0)
    env.reset(seed=0)
    env.x_t = np.array([[5.05, 0.0]])
    env.x_h = np.array([[6.0, 0.0]])  # 0.95 m behind: pushes the target inwards
    terminated = False
    for _ in range(20):
        _, _, terminated, _, info = env.step(np.zeros((1, 2), dtype=np.float32))
        if terminated:
            break
    assert terminated and info["targets_in_goal"] == 1


def test_tutor_target_point_and_command():
    tutor = hd.LyapunovTutor(k=1.2, dt=0.05)
    np.testing.assert_allclose(tutor.target_point([3.0, 4.0]), [3.6, 4.8])
    # herder at (3.5, 4.8): 0.1 m from k x_t -> velocity 0.1 / 0.05 = 2 m/s towards it
    cmd = tutor(np.array([[3.5, 4.8], [3.0, 4.0]]))
    np.testing.assert_allclose(cmd, [[2.0, 0.0]])
    # far away: capped at v_h_max, pointing at k x_t
    cmd = tutor(np.array([[-20.0, 0.0], [10.0, 0.0]]))
    assert np.linalg.norm(cmd) == pytest.approx(14.0) and cmd[0, 0] > 0
    with pytest.raises(ValueError):
        hd.LyapunovTutor(k=1.0)


def test_tutor_stabilises_its_rough_model():
    """On the model (5.11), the herder at k x_t makes V = |x_t|^2 / 2 decrease (5.13)."""
    tutor = hd.LyapunovTutor(k=1.1, rho_er=1.0)
    x_t = np.array([5.0, 2.0])
    for _ in range(200):
        x_h = tutor.target_point(x_t)  # (5.15)
        x_t = x_t + 0.05 * tutor.model_velocity(x_t, x_h)
    assert np.linalg.norm(x_t) < 0.5 * math.hypot(5.0, 2.0)


def test_grid_states_and_actions_in_the_target_frame():
    g = scenario("herding", **{"grid.rho_hat": 1.0}).grid
    assert (g.n_states, g.n_actions) == (1000, 200)
    # herder 0.55 m behind the target on the goal-target line, target at rest
    s = g.state([10.0, 0.0], [10.55, 0.0], [0.0, 0.0])
    assert s == (5 * g.n_angle + 0) * g.n_speed + 0
    # the same configuration rotated by 90 degrees around the goal: the same state
    assert g.state([0.0, 10.0], [0.0, 10.55], [0.0, 0.0]) == s
    assert g.state([10.0, 0.0], [11.5, 0.0], [0.0, 0.0]) == -1  # outside the learning region
    # actions: the heading is measured from the goal-to-target direction
    a = g.nearest_action([-14.0, 0.0], [10.0, 0.0])  # full speed towards the goal
    np.testing.assert_allclose(g.velocity(a, [10.0, 0.0]), [-14.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(g.velocity(a, [0.0, 10.0]), [0.0, -14.0], atol=1e-9)


def test_a_herding_run_records_the_settling_time(cli, tmp_path):
    cli(
        "run",
        "env=herding",
        "algo=ctql",
        "sessions=1",
        "episodes=3",
        "steps=600",
        f"out={tmp_path}",
        check=True,
    )
    import pandas as pd

    ep = pd.read_csv(tmp_path / "episodes.csv")
    assert "settling_time" in ep and len(ep) == 3
    reached = ep["goal"] == 1
    assert (ep.loc[reached, "settling_time"] > 0).all()
    assert ep.loc[~reached, "settling_time"].isna().all()
    assert (ep["settling_time"].fillna(0) <= 600 * 0.05).all()


def test_herding_figures_and_claims_from_runs(cli, tmp_path):
    for algo, e in (("tutor", 1), ("ql", 3), ("ctql", 3)):
        cli(
            "run",
            "env=herding",
            f"algo={algo}",
            "sessions=1",
            f"episodes={e}",
            "steps=400",
            f"out={tmp_path}/{algo}",
            check=True,
        )
    from ctrl_bench import plots, tables

    for fig in ("5.2", "5.3", "5.4", "5.5"):
        assert plots.render(fig, tmp_path, tmp_path / f"{fig}.png").read_bytes()[:4] == b"\x89PNG"
    claims = tables.render("herding", tmp_path)
    assert claims.count("sessions reach the goal") == 3 and "no run" not in claims
    assert (tmp_path / "ctql" / "first_episode.csv").exists()
