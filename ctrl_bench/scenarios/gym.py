"""Any gymnasium env with a Discrete action space: ``env=gym env.id=ID``.

ID is any registered id, including gymnasium's ``module:EnvName-v0`` form, which imports a
user's module (one that registers the env) before making it. Deep agents (``dqn``, ``ctdqn``)
run on a Box observation; tabular agents on a Discrete observation, or on a Box one that
``env.grid`` discretises into uniform cells (one ``[low, high, n]`` per dimension). ``tutor``
and ``random`` run on either. The goal condition of an episode is a return of at least
``env.goal_return`` (none when null). The control metrics k_s and e_s need an error signal:
``env.error`` names the observation entries whose Euclidean norm is the distance from the goal
state (the origin), and ``env.settle_radius`` the band k_s waits for; without them only
J_greedy, the greedy rollout's return, is recorded.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from ctrl_bench import metrics
from ctrl_bench.agents import tabular as tab
from ctrl_bench.checks import ConfigError, get, is_int, is_real, real
from ctrl_bench.run import records
from ctrl_bench.scenarios.base import GoalReturn, Grid, Scenario, check_finite, raw, with_agent


def make(env_id: str, kwargs: dict, steps: int | None = None):
    """``gymnasium.make(env_id, **kwargs)``, episodes cut at ``steps`` when given."""
    extra = {"max_episode_steps": int(steps)} if steps is not None else {}
    return gym.make(env_id, **extra, **kwargs)


def _one_line(e: Exception) -> str:
    return f"{type(e).__name__}: {' '.join(str(e).split())}"[:300]


@dataclass(frozen=True)
class GymScenario(Scenario):
    """A registered gymnasium env, as given.

    :param id: the env's id (``module:EnvName-v0`` imports ``module`` first)
    :param kwargs: keyword arguments of ``gymnasium.make``, as (name, value) pairs
    :param goal_return: the goal condition: an episode's return at least this; None: no goal
    :param grid: the tabular view of a Box observation; None for a Discrete one
    :param error: observation entries whose norm is the distance from the goal state
    :param settle_radius: the band around the goal state that the settling step k_s waits for
    :param n_actions: the size of the Discrete action space
    :param n_obs: the size of a Discrete observation space, 0 for a Box one
    """

    id: str
    kwargs: tuple = ()
    goal_return: float | None = None
    grid: Grid | None = None
    error: tuple[int, ...] | None = None
    settle_radius: float | None = None
    n_actions: int = 0
    n_obs: int = 0

    tabular_hint = " (tabular agents: a Discrete observation, or env.grid to discretise a Box one)"

    @property
    def tabular(self) -> bool:
        return self.n_obs > 0 or self.grid is not None

    @property
    def deep(self) -> bool:
        return self.n_obs == 0

    @classmethod
    def from_config(cls, cfg: dict) -> GymScenario:
        env_id = get(cfg, "env.id")
        if not isinstance(env_id, str) or not env_id.strip():
            raise ConfigError("env.id", env_id, "a registered gymnasium id (module:Name-v0 too)")
        kwargs = get(cfg, "env.kwargs")
        kwargs = {} if kwargs is None else kwargs
        if not isinstance(kwargs, dict):
            raise ConfigError("env.kwargs", kwargs, "a mapping of gymnasium.make's arguments")
        if "max_episode_steps" in kwargs:
            raise ConfigError(
                "env.kwargs.max_episode_steps", kwargs["max_episode_steps"], "set env.steps instead"
            )
        real(cfg, "env.goal_return", optional=True)
        real(cfg, "env.settle_radius", 0.0, lo_open=True, optional=True)
        try:
            env = make(env_id, kwargs)
        except Exception as e:  # noqa: BLE001 - whatever a user's env raises: one line
            raise ConfigError("env.id", env_id, f"gymnasium.make failed ({_one_line(e)})") from None
        try:
            act_space, obs_space = env.action_space, env.observation_space
        finally:
            env.close()
        if not isinstance(act_space, gym.spaces.Discrete):
            raise ConfigError(
                "env.id", env_id, f"its action space is {act_space}: the agents need a Discrete one"
            )
        if isinstance(obs_space, gym.spaces.Discrete):
            n_obs, dims = int(obs_space.n), None
        elif isinstance(obs_space, gym.spaces.Box):
            n_obs, dims = 0, int(np.prod(obs_space.shape))
        else:
            raise ConfigError(
                "env.id", env_id, f"its observation space is {obs_space}: a Box or a Discrete one"
            )
        grid = _grid(get(cfg, "env.grid"), dims)
        error = get(cfg, "env.error")
        if error is not None:
            if dims is None or not (
                isinstance(error, list)
                and error
                and all(is_int(i) and 0 <= i < dims for i in error)
            ):
                where = f"in [0, {dims})" if dims is not None else "of a Box one (this is Discrete)"
                raise ConfigError(
                    "env.error", error, f"null, or a list of observation indices {where}"
                )
            error = tuple(int(i) for i in error)
        if cfg.get("steps") is None:  # N: the env's own step limit
            spec = gym.spec(env_id) if ":" not in env_id else gym.spec(env_id.split(":")[1])
            limit = getattr(spec, "max_episode_steps", None)
            if limit is None:
                raise ConfigError(
                    "env.steps", None, f"{env_id} has no step limit of its own: set one"
                )
            cfg["steps"] = cfg["env"]["steps"] = int(limit)
        n_states = n_obs or (grid.n_states if grid is not None else 0)
        if n_states * int(act_space.n) > 10**8:  # 800 MB of Q-table, per session
            raise ConfigError("env.grid", cfg["env"]["grid"], "at most 1e8 (state, action) cells")
        goal = cfg["env"].get("goal_return")
        radius = cfg["env"].get("settle_radius")
        return cls(
            id=env_id,
            kwargs=tuple(sorted(kwargs.items())),
            goal_return=float(goal) if goal is not None else None,
            grid=grid,
            error=error,
            settle_radius=float(radius) if radius is not None else None,
            n_actions=int(act_space.n),
            n_obs=n_obs,
        )

    def check_agent(self, cfg: dict) -> None:
        if cfg.get("checkpoint_every"):  # any env's state may hold more than its np_random
            raise ConfigError(
                "checkpoint_every", cfg["checkpoint_every"], "0 on env=gym (no mid-session resume)"
            )

    def check_tutor(self, tutor, cfg: dict) -> None:
        """The tutor must give an action of the env's space on its first observation."""
        env = self.make_env(None)
        try:
            obs, _ = env.reset(seed=0)
            a = tutor(obs)
        except Exception as e:  # noqa: BLE001 - a user's tutor: whatever it raises, one line
            raise ConfigError("tutor._target_", cfg["tutor"]["_target_"],
                              f"calling the tutor failed ({_one_line(e)})") from None  # fmt: skip
        finally:
            env.close()
        try:
            ok = int(a) == a and 0 <= int(a) < self.n_actions
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ConfigError(
                "tutor._target_", cfg["tutor"]["_target_"],
                f"it returned {a!r}, not an action of Discrete({self.n_actions})",
            )  # fmt: skip

    # --- tabular agents -------------------------------------------------------------------

    def make_env(self, steps: int):
        return make(self.id, dict(self.kwargs), steps)

    def state(self, obs) -> int:
        return int(obs) if self.grid is None else self.grid.index(obs)

    def run_tabular(self, spec, session, seed, progress=None) -> dict:
        """Q-learning and its tutored variants on the env (a Python loop over the compiled
        switching rules and update of :mod:`ctrl_bench.agents.tabular`)."""
        agent_seed, env_seed = seed.spawn(2)
        rng = np.random.default_rng(agent_seed)
        env = self.make_env(spec.steps)
        env.reset(seed=int(env_seed.generate_state(1)[0]))
        tutor = self.make_tutor(spec.tutor) if spec.tutor else None
        n_states = self.n_obs or self.grid.n_states
        Q = np.zeros((n_states + 1, self.n_actions))  # + an all-zero row: the terminal state
        agent = spec.agent.params()
        out = records.empty(spec.episodes)
        for e in range(spec.episodes):
            bad = self._episode(env, Q, agent, tutor, rng, out[e], None, spec.steps)
            check_finite(0 if bad else -1, session, e, out)
            if progress is not None:
                progress(session, 1)
        ev = records.empty(1)
        traj = np.full((spec.steps + 1, 3), np.nan)
        self._episode(env, Q, agent.evaluation(), tutor, rng, ev[0], traj, spec.steps)
        result = raw(session, out, traj, self._control(traj, float(ev[0, records.RETURN])))
        return with_agent(result, spec, Q)

    def _episode(self, env, Q, agent, tutor, rng, row, traj, steps) -> bool:
        """One episode into ``row`` (records.OUT); True when a return or Q-value is not finite."""
        learn = agent.rule in tab.LEARNING_RULES
        terminal = Q.shape[0] - 1
        obs, _ = env.reset()
        s = self.state(obs)
        if traj is not None:
            self._note(traj, 0, obs)
        ret, finite, k = 0.0, True, 0
        row[records.SOURCES : records.N_OUT] = 0.0
        for k in range(1, steps + 1):
            a, src = tab.select(
                agent.rule, Q[s], agent.epsilon, agent.epsilon_c, agent.beta, agent.sigma, rng
            )
            if a == tab.ASK_TUTOR:
                a = int(tutor(obs))
            obs, r, terminated, truncated, _ = env.step(int(a))
            s2 = terminal if terminated else self.state(obs)
            if learn:
                finite = finite and math.isfinite(
                    tab.q_update(Q, s, a, float(r), s2, agent.alpha, agent.gamma)
                )
            ret += float(r)
            row[records.SOURCES + src] += 1.0
            if traj is not None:
                self._note(traj, k, obs)
            s = s2
            if terminated or truncated:
                break
        row[records.RETURN], row[records.LENGTH] = ret, k
        row[records.GOAL] = float(self.goal_return is not None and ret >= self.goal_return)
        return not (finite and math.isfinite(ret))

    # --- a user's tabular agent -----------------------------------------------------------

    @property
    def user_agents(self) -> bool:
        return self.tabular

    def run_agent(self, spec, session, seed, progress=None) -> dict:
        """A user's tabular agent on the env (:data:`ctrl_bench.agents.base.AGENT_PROTOCOL`),
        seeded as :meth:`run_tabular` seeds Q-learning: the same env draws for the same seed."""
        from ctrl_bench.checks import import_object

        agent_seed, env_seed = seed.spawn(2)
        rng = np.random.default_rng(agent_seed)
        env = self.make_env(spec.steps)
        env.reset(seed=int(env_seed.generate_state(1)[0]))
        tutor = self.make_tutor(spec.tutor) if spec.tutor else None
        make = import_object(spec.agent.factory)
        agent = make(
            self.n_obs or self.grid.n_states, self.n_actions, rng, **dict(spec.agent.kwargs)
        )
        out = records.empty(spec.episodes)
        for e in range(spec.episodes):
            bad = self._agent_episode(env, agent, tutor, out[e], None, spec.steps, learn=True)
            check_finite(0 if bad else -1, session, e, out)
            if progress is not None:
                progress(session, 1)
        ev = records.empty(1)
        traj = np.full((spec.steps + 1, 3), np.nan)
        self._agent_episode(env, agent, tutor, ev[0], traj, spec.steps, learn=False)
        return raw(session, out, traj, self._control(traj, float(ev[0, records.RETURN])))

    def _agent_episode(self, env, agent, tutor, row, traj, steps, learn: bool) -> bool:
        """One episode of a user's agent into ``row``; True when its return is not finite."""
        obs, _ = env.reset()
        s = self.state(obs)
        if traj is not None:
            self._note(traj, 0, obs)
        ret, k = 0.0, 0
        row[records.SOURCES : records.N_OUT] = 0.0
        ask = None
        for k in range(1, steps + 1):
            if tutor is not None:
                ask = functools.partial(tutor, obs)  # the tutor's action here, if asked
            a = int(agent.act(s, not learn, ask))
            src = AGENT_SOURCES.get(getattr(agent, "last_source", "greedy"), tab.SRC_GREEDY)
            obs, r, terminated, truncated, _ = env.step(a)
            s2 = self.state(obs)
            if learn:
                agent.learn(s, a, float(r), s2, bool(terminated))
            ret += float(r)
            row[records.SOURCES + (src if learn else tab.SRC_EXPLOIT)] += 1.0
            if traj is not None:
                self._note(traj, k, obs)
            s = s2
            if terminated or truncated:
                break
        if learn and hasattr(agent, "end_episode"):
            agent.end_episode()
        row[records.RETURN], row[records.LENGTH] = ret, k
        row[records.GOAL] = float(self.goal_return is not None and ret >= self.goal_return)
        return not math.isfinite(ret)

    # --- deep agents ----------------------------------------------------------------------

    def make_deep_env(self, steps: int) -> GoalReturn:
        return GoalReturn(self.make_env(steps), self.goal_return)

    def make_video_env(self, steps: int) -> GoalReturn:
        kwargs = {**dict(self.kwargs), "render_mode": "rgb_array"}
        return GoalReturn(make(self.id, kwargs, steps), self.goal_return)

    def evaluate(self, act, env, steps: int, seed: int):
        """One rollout of ``act``: J_greedy, and k_s, e_s on ``env.error`` when set."""
        obs, _ = env.reset(seed=seed)
        traj = np.full((steps + 1, 3), np.nan)
        self._note(traj, 0, obs)
        ret = 0.0
        for k in range(1, steps + 1):
            obs, r, terminated, truncated, _ = env.step(int(act(obs)))
            ret += float(r)
            self._note(traj, k, obs)
            if terminated or truncated:
                break
        return self._control(traj, ret), traj

    # --- records --------------------------------------------------------------------------

    def _note(self, traj, k, obs) -> None:
        """(x1, x2, error) of step k: the error entries (or the first two), their norm."""
        x = np.atleast_1d(np.asarray(obs, dtype=np.float64)).ravel()
        idx = self.error if self.error is not None else (0, 1)
        for j, i in enumerate(idx[:2]):
            if i < x.size:
                traj[k, j] = x[i]
        if self.error is not None:
            traj[k, 2] = float(np.linalg.norm(x[list(self.error)]))

    def _control(self, traj, ret: float) -> dict:
        errors = traj[~np.isnan(traj[:, 2]), 2]
        if self.error is None or self.settle_radius is None or errors.size == 0:
            return {"k_s": None, "e_s": None, "J_greedy": ret}
        return metrics.control_metrics(errors, self.settle_radius, ret)


# a user's agent's ``last_source``: who chose its action, as the records count it
AGENT_SOURCES = {"greedy": tab.SRC_GREEDY, "random": tab.SRC_RANDOM, "tutor": tab.SRC_TUTOR}


def _grid(value, dims: int | None) -> Grid | None:
    """``env.grid``: null, or one [low, high, n] per dimension of a Box observation."""
    if value is None:
        return None
    ok = (
        dims is not None
        and isinstance(value, list)
        and len(value) == dims
        and all(
            isinstance(b, list)
            and len(b) == 3
            and is_real(b[0])
            and is_real(b[1])
            and b[0] < b[1]
            and is_int(b[2])
            and b[2] >= 1
            for b in value
        )
    )
    if not ok:
        what = (
            "null for a Discrete observation"
            if dims is None
            else (f"one [low, high, n] per observation dimension ({dims}), low < high, n >= 1")
        )
        raise ConfigError("env.grid", value, what)
    return Grid(tuple((float(lo), float(hi), int(n)) for lo, hi, n in value))
