"""The tutored classes on the envs stable-baselines3 takes: several envs (each env's coin,
tutor call and episodes), omega = 0 bit for bit the stock class at 1 and 4 envs, Dict
observations and HER, VecNormalize's raw observation for the tutor, the algorithm's own
positional arguments, a bad tutor action refused at its first call, save / load / set_env
across env counts."""

import inspect

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, SAC, TD3, HerReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from ctrl_bench.agents.ctdqn import CTDQN, EpisodeRecorder
from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR
from ctrl_bench.agents.tutored import CTQRDQN, CTSAC, CTTD3
from ctrl_bench.run.records import LENGTH, OUT, SOURCES

CLASSES = {"dqn": CTDQN, "qrdqn": CTQRDQN, "sac": CTSAC, "td3": CTTD3}
STOCK = {"dqn": DQN, "qrdqn": QRDQN, "sac": SAC, "td3": TD3}
DISCRETE = ("dqn", "qrdqn")
TUTOR_COL, RANDOM_COL, GREEDY_COL = (SOURCES + s for s in (SRC_TUTOR, SRC_RANDOM, SRC_GREEDY))


def _small(name, **kw):
    """Tiny settings of each class: small nets and buffers, a step per update."""
    common = dict(buffer_size=500, batch_size=8, train_freq=1, gradient_steps=1, device="cpu",
                  policy_kwargs={"net_arch": [8]})  # fmt: skip
    if name in DISCRETE:  # a constant epsilon: random and greedy steps both
        common.update(exploration_initial_eps=0.3, exploration_final_eps=0.3)
        if name == "qrdqn":
            common["policy_kwargs"] = {"net_arch": [8], "n_quantiles": 5}
    return {**common, **kw}


class Line(gym.Env):
    """A point on a line, its env index in its observation ([x, index]); the episode is
    truncated after ``length`` steps; ``last`` is the observation it returned last."""

    def __init__(self, index=0, length=5, continuous=False, offset=0.0):
        self.index, self.length, self.offset = index, length, offset
        self.observation_space = spaces.Box(-1e3, 1e3, (2,), np.float32)
        self.action_space = (spaces.Box(-1.0, 1.0, (1,), np.float32) if continuous
                             else spaces.Discrete(3))  # fmt: skip

    def _obs(self):
        self.last = np.array([self.offset + self.x, self.index], np.float32)
        return self.last.copy()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.k = float(self.np_random.uniform(-1, 1)), 0
        return self._obs(), {}

    def step(self, action):
        u = float(np.asarray(action).reshape(-1)[0])
        self.x += 0.1 * (u if isinstance(self.action_space, spaces.Box) else u - 1)
        self.k += 1
        done = self.k == self.length
        return self._obs(), -(self.x**2), False, done, {"goal": done and abs(self.x) < 0.5}


class GoalLine(gym.Env):
    """A goal env of HER's form: {observation: [x, index], achieved_goal: [x], desired_goal:
    [g]}, a reward of -1 until |x - g| < 0.1 (``compute_reward``), ten steps an episode."""

    def __init__(self, index=0, continuous=True):
        self.index = index
        box = lambda n: spaces.Box(-10.0, 10.0, (n,), np.float32)  # noqa: E731
        self.observation_space = spaces.Dict(
            {"observation": box(2), "achieved_goal": box(1), "desired_goal": box(1)}
        )
        self.action_space = (spaces.Box(-1.0, 1.0, (1,), np.float32) if continuous
                             else spaces.Discrete(3))  # fmt: skip

    def _obs(self):
        self.last = {"observation": np.array([self.x, self.index], np.float32),
                     "achieved_goal": np.array([self.x], np.float32),
                     "desired_goal": np.array([self.g], np.float32)}  # fmt: skip
        return {k: v.copy() for k, v in self.last.items()}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.g = (float(v) for v in self.np_random.uniform(-1, 1, 2))
        self.k = 0
        return self._obs(), {}

    def compute_reward(self, achieved_goal, desired_goal, info):
        return -(np.abs(achieved_goal - desired_goal).sum(-1) > 0.1).astype(np.float32)

    def step(self, action):
        u = float(np.asarray(action).reshape(-1)[0])
        self.x += 0.2 * (u if isinstance(self.action_space, spaces.Box) else u - 1)
        self.k += 1
        obs = self._obs()
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], {}))
        return obs, reward, False, self.k == 10, {"goal": reward == 0.0}


def _vec(make, n):
    return DummyVecEnv([lambda i=i: make(i) for i in range(n)])


class SeenTutor:
    """A tutor that notes the observation it gets: the action towards 0 (or the goal)."""

    def __init__(self, discrete: bool):
        self.discrete, self.seen = discrete, []

    def __call__(self, obs):
        self.seen.append(obs)
        err = obs["desired_goal"][0] - obs["achieved_goal"][0] if isinstance(obs, dict) else (
            -obs[0])  # fmt: skip
        return int(np.sign(err)) + 1 if self.discrete else np.array([np.clip(5 * err, -1, 1)])


class Acted(BaseCallback):
    """Who acted and what was done in each env at each step."""

    def __init__(self):
        super().__init__()
        self.sources, self.actions = [], []

    def _on_step(self) -> bool:
        self.sources.append(self.model.last_source)
        self.actions.append(np.array(self.locals["actions"]))
        return True


# --- several envs ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(CLASSES))
def test_two_envs_each_draw_their_coin_and_record_their_episodes(name):
    """n_envs = 2, omega = 0.5: the tutor gets each env's own observation, and every env's
    episodes are rows, in the order they end (env 0 every 5 steps, env 1 every 7: at step 35
    both, env 0 first), their actors summing to their lengths."""
    lengths = (5, 7)
    venv = _vec(lambda i: Line(i, lengths[i], continuous=name not in DISCRETE), 2)
    tutor = SeenTutor(name in DISCRETE)
    model = CLASSES[name]("MlpPolicy", venv, tutor=tutor, omega=0.5, seed=1,
                          **_small(name, learning_starts=10))  # fmt: skip
    rec, acted = EpisodeRecorder(12), Acted()
    model.learn(10_000, callback=[acted, rec])
    assert rec.e == 12 and model.num_timesteps == 70  # 35 steps of each env
    ends = sorted((s, i) for i, n in enumerate(lengths) for s in range(n, 36, n))
    np.testing.assert_array_equal(rec.env_index, [i for _, i in ends])
    np.testing.assert_array_equal(rec.out[:, LENGTH], [lengths[i] for _, i in ends])
    counts = rec.out[:, SOURCES : len(OUT)]
    np.testing.assert_array_equal(counts.sum(axis=1), rec.out[:, LENGTH])
    sources = np.array(acted.sources)
    assert sources.shape == (35, 2) and (sources[:5] == SRC_RANDOM).all()  # the warm-up
    for i in (0, 1):  # each env's tutor steps: its coins, its rows, its observations
        rows = rec.env_index == i
        n_tutor = (sources[:, i] == SRC_TUTOR).sum()
        assert n_tutor == counts[rows, SRC_TUTOR].sum() == sum(o[1] == i for o in tutor.seen)
        assert 0 < n_tutor < 30  # omega = 0.5 of its 30 steps after the warm-up
    assert all(o.shape == (2,) for o in tutor.seen)
    assert not (sources[:, 0] == sources[:, 1]).all()  # a coin per env
    if name in DISCRETE:  # epsilon-greedy in the envs the tutor left
        assert (sources[5:] == SRC_RANDOM).any() and (sources[5:] == SRC_GREEDY).any()
    plain, with_env = rec.frame(), rec.frame(env=True)  # episodes.csv's columns, or the env too
    assert "env" not in plain and list(with_env.columns) == [*plain.columns, "env"]
    np.testing.assert_array_equal(with_env["env"], rec.env_index)


@pytest.mark.parametrize("name", ["dqn", "sac"])
def test_one_env_keeps_last_source_an_array_of_one_code(name):
    venv = _vec(lambda i: Line(i, 5, continuous=name != "dqn"), 1)
    model = CLASSES[name]("MlpPolicy", venv, tutor=SeenTutor(name == "dqn"), omega=0.5,
                          seed=0, **_small(name, learning_starts=5))  # fmt: skip
    acted = Acted()
    model.learn(40, callback=acted)
    assert all(s.shape == (1,) for s in acted.sources)
    assert {int(s[0]) for s in acted.sources[5:]} >= {SRC_TUTOR}
    assert acted.sources[0] is not acted.sources[1]  # a fresh array per step


def test_a_batched_tutor_is_called_once_a_step_on_every_env():
    calls = []

    def tutor(obs):
        calls.append(obs)
        return obs[:, 1].astype(int)  # env i's action: i

    tutor.batched = True
    model = CTDQN("MlpPolicy", _vec(lambda i: Line(i, 6), 3), tutor=tutor, omega=0.5, seed=2,
                  **_small("dqn", learning_starts=0))  # fmt: skip
    acted = Acted()
    model.learn(90, callback=acted)
    sources, actions = np.array(acted.sources), np.array(acted.actions)
    tutored = sources == SRC_TUTOR
    assert len(calls) == tutored.any(axis=1).sum() and all(c.shape == (3, 2) for c in calls)
    assert tutored.sum() > 0 and (tutored.sum(axis=1) < 3).any()
    np.testing.assert_array_equal(actions[tutored], np.nonzero(tutored)[1])


def test_a_batched_tutor_of_the_wrong_count_is_refused():
    tutor = lambda obs: np.zeros(2, int)  # noqa: E731
    tutor.batched = True
    model = CTDQN("MlpPolicy", _vec(lambda i: Line(i, 6), 3), tutor=tutor, omega=1.0, seed=2,
                  **_small("dqn", learning_starts=0))  # fmt: skip
    with pytest.raises(ValueError, match="first axis of 3"):
        model.learn(10)


# --- omega = 0 is the stock class, bit for bit -------------------------------------------------


def _stock_run(cls, name, n_envs, **tutored):
    env_id = "CartPole-v1" if name in DISCRETE else "Pendulum-v1"
    venv = make_vec_env(env_id, n_envs=n_envs, vec_env_cls=DummyVecEnv)
    kw = _small(name, learning_starts=40, batch_size=16)
    if name in DISCRETE:  # a decaying epsilon, as DQN's default schedule
        kw.update(exploration_initial_eps=1.0, exploration_final_eps=0.05,
                  exploration_fraction=0.5, target_update_interval=50)  # fmt: skip
    if name == "td3":
        kw["action_noise"] = NormalActionNoise(np.zeros(1), 0.3 * np.ones(1))
    model = cls("MlpPolicy", venv, seed=7, **kw, **tutored)
    model.learn(160)
    return model


@pytest.mark.parametrize("n_envs", [1, 4])
@pytest.mark.parametrize("name", list(CLASSES))
def test_omega_zero_is_the_stock_class_bit_for_bit(name, n_envs):
    """Same seed, omega = 0: the same weights and the same replay buffer as the stock class
    (CartPole-v1 for DQN's family, Pendulum-v1 for SAC and TD3), at 1 and at 4 envs."""

    def tutor(obs):
        raise AssertionError("the tutor was called with omega = 0")

    ours = _stock_run(CLASSES[name], name, n_envs, tutor=tutor, omega=0.0)
    theirs = _stock_run(STOCK[name], name, n_envs)
    for p, q in zip(ours.policy.state_dict().values(), theirs.policy.state_dict().values(),
                    strict=True):  # fmt: skip
        assert np.array_equal(p.numpy(), q.numpy())
    a, b = ours.replay_buffer, theirs.replay_buffer
    assert a.pos == b.pos > 0 and a.n_envs == b.n_envs == n_envs
    for key in ("observations", "next_observations", "actions", "rewards", "dones"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert (ours.last_source != SRC_TUTOR).all() and ours.last_source.shape == (n_envs,)


# --- Dict observations, HER -------------------------------------------------------------------


@pytest.mark.parametrize("name,n_envs", [("sac", 2), ("td3", 1), ("td3", 2)])
def test_her_trains_tutored_on_a_goal_env(name, n_envs):
    """HerReplayBuffer, omega = 0.5: the tutor gets its env's own dict (each key's row), its
    actions are stored (scaled to [-1, 1]) and recorded."""
    venv = _vec(lambda i: GoalLine(i), n_envs)
    tutor = SeenTutor(discrete=False)
    model = CLASSES[name]("MultiInputPolicy", venv, tutor=tutor, omega=0.5, seed=0,
                          replay_buffer_class=HerReplayBuffer,
                          replay_buffer_kwargs={"n_sampled_goal": 2},
                          **_small(name, learning_starts=30, buffer_size=1000))  # fmt: skip
    rec, acted = EpisodeRecorder(15 * n_envs), Acted()
    model.learn(100_000, callback=[acted, rec])
    assert rec.e == 15 * n_envs and model.num_timesteps == 150 * n_envs
    assert rec.out[:, TUTOR_COL].sum() == len(tutor.seen) > 0
    for obs in tutor.seen:
        assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
        assert obs["observation"].shape == (2,) and obs["achieved_goal"].shape == (1,)
    sources, actions = np.array(acted.sources), np.array(acted.actions)
    steps, envs = np.nonzero(sources[: model.replay_buffer.pos] == SRC_TUTOR)  # stored steps
    # the buffer holds each tutor action as the env took it (the space is [-1, 1] already):
    # the tutor's law on that env's own stored observation
    stored = model.replay_buffer.actions[steps, envs, 0]
    np.testing.assert_allclose(stored, actions[steps, envs, 0], atol=1e-6)  # scale's rounding
    obs = model.replay_buffer.observations
    err = obs["desired_goal"][steps, envs, 0] - obs["achieved_goal"][steps, envs, 0]
    np.testing.assert_allclose(stored, np.clip(5 * err, -1, 1), rtol=1e-5, atol=1e-6)


def test_ctdqn_trains_tutored_on_a_dict_observation_env():
    venv = _vec(lambda i: GoalLine(i, continuous=False), 2)
    tutor = SeenTutor(discrete=True)
    model = CTDQN("MultiInputPolicy", venv, tutor=tutor, omega=0.5, seed=0,
                  **_small("dqn", learning_starts=10))  # fmt: skip
    rec = EpisodeRecorder(20)
    model.learn(10_000, callback=rec)
    assert rec.e == 20 and rec.out[:, TUTOR_COL].sum() == len(tutor.seen) > 0
    assert all(set(o) == {"observation", "achieved_goal", "desired_goal"} for o in tutor.seen)
    assert {int(o["observation"][1]) for o in tutor.seen} == {0, 1}  # both envs' own rows
    assert rec.out[:, RANDOM_COL].sum() > 0 and rec.out[:, GREEDY_COL].sum() > 0


# --- VecNormalize ------------------------------------------------------------------------------


@pytest.mark.parametrize("batched", [False, True])
def test_the_tutor_gets_the_raw_observation_under_vecnormalize(batched):
    """Observations near 100: the networks see them normalised, the tutor as the env
    returned them."""
    raw = _vec(lambda i: Line(i, 8, continuous=True, offset=100.0), 2)
    venv = VecNormalize(raw, norm_obs=True, norm_reward=False)
    seen = []  # (what the tutor got, the envs' own last observations, what the policy sees)

    def tutor(obs):
        seen.append((obs, np.stack([e.last for e in raw.envs]), model._last_obs.copy()))
        return -(obs[..., :1] - 100.0)

    tutor.batched = batched
    model = CTSAC("MlpPolicy", venv, tutor=tutor, omega=0.5, seed=0,
                  **_small("sac", learning_starts=8))  # fmt: skip
    model.learn(80)
    assert len(seen) > 5
    for obs, own, normalised in seen:
        np.testing.assert_array_equal(obs, own if batched else own[int(obs[1])])
        assert np.abs(obs[..., 0] - 100.0).max() < 5
        assert np.abs(normalised[:, 0] - own[:, 0]).min() > 50  # not what the policy sees


# --- arguments as stable-baselines3 takes them -------------------------------------------------


def test_positional_arguments_are_the_algorithms():
    assert CTDQN("MlpPolicy", "CartPole-v1", 5e-3).learning_rate == 5e-3
    assert DQN("MlpPolicy", "CartPole-v1", 5e-3).learning_rate == 5e-3
    model = CTSAC("MlpPolicy", "Pendulum-v1", 1e-3, 5000, device="cpu")
    assert (model.learning_rate, model.buffer_size, model.tutor, model.omega) == (
        1e-3, 5000, None, 0.0)  # fmt: skip
    for cls in CLASSES.values():
        params = inspect.signature(cls.__init__).parameters
        assert params["tutor"].kind is params["omega"].kind is inspect.Parameter.KEYWORD_ONLY


@pytest.mark.parametrize("omega", [True, False, np.True_, "0.5", None, float("nan"), -0.1, 1.5])
def test_omega_must_be_a_real_number_in_the_unit_interval(omega):
    with pytest.raises(ValueError, match="omega"):
        CTDQN("MlpPolicy", "CartPole-v1", tutor=lambda o: 0, omega=omega)


@pytest.mark.parametrize("omega", [0, 1, np.float32(0.25), 0.5])
def test_omega_of_any_real_type_is_taken(omega):
    model = CTDQN("MlpPolicy", "CartPole-v1", tutor=lambda o: 0, omega=omega)
    assert model.omega == float(omega) and type(model.omega) is float


def test_a_tutor_must_be_callable():
    with pytest.raises(ValueError, match="callable"):
        CTSAC("MlpPolicy", "Pendulum-v1", tutor=np.zeros(1), omega=0.5)


BAD_DISCRETE = [float("nan"), 0.7, np.array([1, 2]), 3, -1, True, np.bool_(False), "left", None]
BAD_BOX = [float("nan"), np.array([np.inf]), -np.inf, np.array([0.1, 0.2]), "x", None,
           np.array([[0.1, 0.2]])]  # fmt: skip
BAD = [(n, a) for n in DISCRETE for a in BAD_DISCRETE] + [
    (n, a) for n in ("sac", "td3") for a in BAD_BOX]  # fmt: skip


@pytest.mark.parametrize("name,bad", BAD, ids=lambda v: repr(v)[:20])
def test_a_bad_tutor_action_is_refused_at_its_first_call(name, bad):
    calls = []

    def tutor(obs):
        calls.append(obs)
        return bad

    venv = _vec(lambda i: Line(i, 5, continuous=name not in DISCRETE), 1)
    model = CLASSES[name]("MlpPolicy", venv, tutor=tutor, omega=1.0, seed=0,
                          **_small(name, learning_starts=0))  # fmt: skip
    with pytest.raises(ValueError, match="tutor") as err:
        model.learn(20)
    assert str(model.action_space) in str(err.value) and repr(bad) in str(err.value)
    assert len(calls) == 1 and model.replay_buffer.size() == 0 and model.num_timesteps == 0


GOOD = [("dqn", v, 2) for v in (2, np.int64(2), 2.0, np.array(2), np.array([2]), np.int8(2))] + [
    ("sac", v, u) for v, u in ((0.5, 0.5), ([0.5], 0.5), (np.array([[0.5]]), 0.5),
                               (7.0, 1.0), (-1e300, -1.0), (np.float64(0.25), 0.25))]  # fmt: skip


@pytest.mark.parametrize("name,good,taken", GOOD, ids=lambda v: repr(v)[:20])
def test_a_tutor_action_of_the_space_is_taken_a_box_one_clipped(name, good, taken):
    venv = _vec(lambda i: Line(i, 5, continuous=name != "dqn"), 1)
    model = CLASSES[name]("MlpPolicy", venv, tutor=lambda o: good, omega=1.0, seed=0,
                          **_small(name, learning_starts=0))  # fmt: skip
    model.learn(10)
    np.testing.assert_array_equal(model.replay_buffer.actions[:10, 0, 0], taken)


# --- save, load, set_env ---------------------------------------------------------------------


def tutor_towards_zero(obs):  # a module's function: saved by reference
    return np.array([np.clip(-obs[0], -1.0, 1.0)])


def tutor_discrete(obs):
    return 0 if obs[0] > 0 else 2


@pytest.mark.parametrize("name", ["dqn", "sac"])
def test_save_load_and_set_env_across_env_counts(name, tmp_path):
    discrete = name == "dqn"
    tutor = tutor_discrete if discrete else tutor_towards_zero
    vec = lambda n: _vec(lambda i: Line(i, 5, continuous=not discrete), n)  # noqa: E731
    cls, stock = CLASSES[name], STOCK[name]
    model = cls("MlpPolicy", vec(2), tutor=tutor, omega=0.5, seed=0,
                **_small(name, learning_starts=4))  # fmt: skip
    model.learn(20)
    model.save(tmp_path / "m.zip")
    stock("MlpPolicy", vec(2), seed=0, **_small(name)).save(tmp_path / "s.zip")
    for n in (3, 1):  # load with another count of envs, as the stock class does
        loaded = cls.load(tmp_path / "m.zip", env=vec(n))
        assert loaded.n_envs == n and loaded.omega == 0.5
        assert loaded.tutor.__name__ == tutor.__name__
        rec, acted = EpisodeRecorder(4 * n), Acted()
        loaded.learn(100, callback=[acted, rec], reset_num_timesteps=True)
        assert rec.e == 4 * n and acted.sources[-1].shape == (n,)
        assert (np.array(acted.sources) == SRC_TUTOR).any()
        assert stock.load(tmp_path / "s.zip", env=vec(n)).n_envs == n
    loaded = cls.load(tmp_path / "m.zip")  # no env: set_env with the saved count
    loaded.set_env(vec(2))
    loaded.learn(10)
    assert loaded.last_source.shape == (2,)
    for model_ in (loaded, stock.load(tmp_path / "s.zip")):  # another count: both refuse
        with pytest.raises(AssertionError, match="number of environments"):
            model_.set_env(vec(3))
