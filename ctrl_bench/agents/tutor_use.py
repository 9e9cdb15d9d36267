"""Ways of using a tutor (``tutor_use=NAME``): who decides, at a training step, that the tutor
acts instead of the agent.

The thesis's way (``ctrl``, eq. 5.10) is a coin of probability omega at every step; it needs no
object here (the engines draw that coin themselves, as they always have). The others:

- ``decay``: the same coin, its probability falling from omega to 0 over a stated fraction of
  training, linearly or exponentially (to 1% of omega at the end of the fraction, then 0);
- ``jsrl``: jump-start RL (Uchendu et al., 2023): the tutor acts for the first h steps of every
  episode, the agent after; h starts at ``horizon`` and shrinks by ``horizon / stages`` each time
  the mean return of the last ``window`` episodes reaches ``threshold`` (a curriculum);
- ``budget``: action advice on a budget (Torrey and Taylor, 2013): at most ``budget`` tutor
  actions in a session, spent at the first steps (``mode: early``) or only where the agent's
  Q-values spread by less than ``spread`` (``mode: uncertain``: it cannot tell its actions
  apart);
- ``prefill``: the tutor acts alone for the first ``steps`` steps of the session (its
  transitions fill the replay buffer first), the agent explores by its own rule after;
- ``residual`` (Box actions: SAC, TD3): residual policy learning (Silver et al., 2018;
  Johannink et al., 2019): the action is the tutor's plus the agent's correction, bounded to
  ``scale`` times the space's half-range, clipped to the space (:class:`ResidualEnv`: the
  agent learns on the env seen through the tutor; no step is the tutor's alone, so the
  records' tutor share reads 0, and the tutor's advice is every step).

Each strategy keeps its state per session (a budget, a horizon, the episodes' returns) and per
env where there are several (the step within the episode), and saves it with a checkpoint.
A strategy's decision replaces the omega coin only; warm-up steps (``learning_starts``) stay
uniform random, and where the tutor does not act the agent explores as it would untutored.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np

STRATEGIES = ("ctrl", "decay", "jsrl", "budget", "prefill", "residual")


class TutorUse:
    """A way of using the tutor: :meth:`decide` at each training step of env ``i``,
    :meth:`stepped` after it, :meth:`state` / :meth:`restore` for checkpoints.

    :param n_envs: the envs of the session
    :param total_steps: the session's training steps (episodes x steps), for schedules
    """

    name = "ctrl"
    needs_q = False  # decide reads the agent's Q-values at the observation

    def __init__(self, n_envs: int = 1, total_steps: int = 0):
        self.n_envs = n_envs
        self.total_steps = total_steps
        self.k = np.zeros(n_envs, dtype=np.int64)  # each env's step within its episode
        self.ret = np.zeros(n_envs)  # each env's return so far in its episode
        self.advice = 0  # tutor actions so far in the session

    def decide(self, i: int, coin: Callable[[], float], t: int, q=None) -> bool:
        """Whether the tutor acts at env ``i``'s step ``t`` (``t``: the session's steps so far;
        ``q``: a callable giving the agent's Q-values there, for a strategy that ``needs_q``)."""
        raise NotImplementedError

    def acted(self) -> None:
        """The tutor acted at this step (counted: the session's advice)."""
        self.advice += 1

    def stepped(self, i: int, reward: float, done: bool) -> None:
        """Env ``i`` took its step (``done``: its episode ended)."""
        self.k[i] += 1
        self.ret[i] += float(reward)
        if done:
            self.episode_end(float(self.ret[i]))
            self.k[i] = 0
            self.ret[i] = 0.0

    def episode_end(self, ret: float) -> None:
        """An episode ended with return ``ret``."""

    def state(self) -> dict:
        return {"k": self.k.copy(), "ret": self.ret.copy(), "advice": self.advice}

    def restore(self, state: dict) -> None:
        self.k = np.asarray(state["k"]).copy()
        self.ret = np.asarray(state["ret"], dtype=float).copy()
        self.advice = int(state["advice"])


class Decay(TutorUse):
    """omega's coin with omega falling to 0 over ``fraction`` of training."""

    name = "decay"

    def __init__(self, omega: float, fraction: float, schedule: str, **kw):
        super().__init__(**kw)
        self.omega, self.fraction, self.schedule = float(omega), float(fraction), schedule

    def omega_at(self, t: int) -> float:
        end = self.fraction * self.total_steps
        if end <= 0 or t >= end:
            return 0.0
        x = t / end
        if self.schedule == "linear":
            return self.omega * (1.0 - x)
        return self.omega * 0.01**x  # exponential: to 1% of omega at the end of the fraction

    def decide(self, i, coin, t, q=None) -> bool:
        w = self.omega_at(t)
        return w > 0.0 and coin() < w


class JumpStart(TutorUse):
    """The tutor for the first h steps of every episode; h shrinks on a curriculum."""

    name = "jsrl"

    def __init__(self, horizon: int, stages: int, threshold: float, window: int, **kw):
        super().__init__(**kw)
        self.horizon, self.stages = int(horizon), int(stages)
        self.threshold, self.window = float(threshold), int(window)
        self.h = self.horizon
        self.recent: deque = deque(maxlen=self.window)

    def decide(self, i, coin, t, q=None) -> bool:
        return bool(self.k[i] < self.h)

    def episode_end(self, ret: float) -> None:
        self.recent.append(ret)
        if len(self.recent) == self.window and np.mean(self.recent) >= self.threshold:
            step = max(1, math.ceil(self.horizon / self.stages))
            self.h = max(0, self.h - step)
            self.recent.clear()  # the next stage is judged on its own episodes

    def state(self) -> dict:
        return {**super().state(), "h": self.h, "recent": list(self.recent)}

    def restore(self, state: dict) -> None:
        super().restore(state)
        self.h = int(state["h"])
        self.recent = deque(state["recent"], maxlen=self.window)


class Budget(TutorUse):
    """At most ``budget`` tutor actions a session: early, or where the agent is uncertain."""

    name = "budget"

    def __init__(self, budget: int, mode: str, spread: float | None, **kw):
        super().__init__(**kw)
        self.budget, self.mode = int(budget), mode
        self.spread = None if spread is None else float(spread)
        self.needs_q = mode == "uncertain"

    def decide(self, i, coin, t, q=None) -> bool:
        if self.advice >= self.budget:
            return False
        if self.mode == "early":
            return True
        values = np.asarray(q(), dtype=float).ravel()
        return bool(values.max() - values.min() < self.spread)


class Prefill(TutorUse):
    """The tutor alone for the session's first ``steps`` steps."""

    name = "prefill"

    def __init__(self, steps: int, **kw):
        super().__init__(**kw)
        self.steps = int(steps)

    def decide(self, i, coin, t, q=None) -> bool:
        return t < self.steps


def make(
    params: dict | tuple,
    omega: float,
    n_envs: int,
    total_steps: int,
    episode_steps: int = 0,
    goal_return: float | None = None,
) -> TutorUse | None:
    """The strategy a ``tutor_use`` config node names (``params``: its keys, ``name`` among
    them; as (key, value) pairs where frozen), or None for the thesis's coin (``ctrl``, or no
    node). ``episode_steps`` and ``goal_return`` stand for jsrl's null horizon and threshold."""
    p = dict(params or {})
    if p.get("horizon", 0) is None:
        p["horizon"] = episode_steps
    if p.get("threshold", 0) is None:
        p["threshold"] = goal_return
    name = p.pop("name", "ctrl")
    kw = {"n_envs": n_envs, "total_steps": total_steps}
    if name == "ctrl":
        return None
    if name == "decay":
        return Decay(omega, p["fraction"], p["schedule"], **kw)
    if name == "jsrl":
        return JumpStart(p["horizon"], p["stages"], p["threshold"], p["window"], **kw)
    if name == "budget":
        return Budget(p["budget"], p["mode"], p.get("spread"), **kw)
    if name == "prefill":
        return Prefill(p["steps"], **kw)
    if name == "residual":
        return None  # not a decision: the env is seen through the tutor (ResidualEnv)
    raise ValueError(f"tutor_use={name!r}: one of {', '.join(STRATEGIES)}")


def check(cfg: dict) -> None:
    """Refuse a ``tutor_use`` node whose name or parameters are not allowed (one line)."""
    from ctrl_bench.checks import ConfigError, choice, integer, real

    node = cfg.get("tutor_use")
    if node is None:
        return
    if not isinstance(node, dict):
        raise ConfigError("tutor_use", node, "a config group: tutor_use=" + "|".join(STRATEGIES))
    choice(cfg, "tutor_use.name", set(STRATEGIES))
    name = node["name"]
    if name == "decay":
        real(cfg, "tutor_use.fraction", 0.0, 1.0, lo_open=True)
        choice(cfg, "tutor_use.schedule", {"linear", "exponential"})
    elif name == "jsrl":
        integer(cfg, "tutor_use.horizon", 0, optional=True)
        integer(cfg, "tutor_use.stages", 1)
        integer(cfg, "tutor_use.window", 1)
        if node.get("threshold") is None and cfg["env"].get("goal_return") is None:
            raise ConfigError(
                "tutor_use.threshold", None, "a return: this env has no goal return to stand for it"
            )
        if node.get("threshold") is not None:
            real(cfg, "tutor_use.threshold")
    elif name == "budget":
        integer(cfg, "tutor_use.budget", 0)
        choice(cfg, "tutor_use.mode", {"early", "uncertain"})
        if node["mode"] == "uncertain":
            real(cfg, "tutor_use.spread", 0.0, lo_open=True)
    elif name == "prefill":
        integer(cfg, "tutor_use.steps", 0)
    elif name == "residual":
        real(cfg, "tutor_use.scale", 0.0, lo_open=True)


def residual_scale(params: dict | tuple) -> float | None:
    """``tutor_use=residual``'s scale, or None for any other way of using the tutor."""
    p = dict(params or {})
    return float(p["scale"]) if p.get("name") == "residual" else None


def _wrapper_base():
    import gymnasium as gym

    return gym.Wrapper


class ResidualEnv(_wrapper_base()):
    """An env with Box actions seen through its tutor: the agent's action ``a`` in
    ``[-1, 1]^n`` is a correction of ``scale`` times the space's half-range, added to the
    tutor's action at the observation, the sum clipped to the space (residual policy
    learning). Every other attribute is the env's.

    :param env: the env (a Box action space)
    :param tutor: callable from the env's observation to an action of its space
    :param scale: the correction's bound, a fraction of the half-range
    """

    def __init__(self, env, tutor, scale: float):
        import gymnasium as gym

        space = env.action_space
        if not isinstance(space, gym.spaces.Box):
            raise ValueError(f"tutor_use=residual needs Box actions, not {space}")
        super().__init__(env)
        self.tutor, self.scale = tutor, float(scale)
        self.action_space = gym.spaces.Box(-1.0, 1.0, space.shape, np.float32)
        self._half = (space.high - space.low) / 2.0
        self._obs = None

    def __getattr__(self, name):  # the env's own attributes (its state, its rng_state, ...)
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.env, name)

    def action(self, a) -> np.ndarray:
        """The env's action for the agent's ``a``: the tutor's plus the bounded correction."""
        space = self.env.action_space
        base = np.asarray(self.tutor(self._obs), dtype=np.float64).reshape(space.shape)
        corr = self.scale * self._half * np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        return np.clip(base + corr.reshape(space.shape), space.low, space.high).astype(space.dtype)

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self._obs = obs
        return obs, info

    def step(self, a):
        obs, r, terminated, truncated, info = self.env.step(self.action(a))
        self._obs = obs
        return obs, r, terminated, truncated, info
