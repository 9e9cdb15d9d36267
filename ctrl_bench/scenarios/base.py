"""The Scenario interface: what a problem gives the runner, and nothing the runner must know.

A scenario is chosen by the ``_target_`` of its ``conf/env/*.yaml`` (a class, imported by name);
:meth:`Scenario.from_config` validates the scenario's own keys (``env.*``, and ``tutor.*`` where
it knows its tutor) and returns the instance, a frozen dataclass of typed values. The runner then
calls only the methods below, so a new problem is one module and its yaml files:

- tabular agents (``ql``, ``ctql``, ``pctql``, ``mpql``, ``tutor``, ``random``): the scenario
  owns the whole session loop, :meth:`Scenario.run_tabular` (it may compile it with numba);
- deep agents (``dqn``, ``ctdqn``): the runner trains stable-baselines3 on
  :meth:`Scenario.make_deep_env` (a gymnasium env that reports ``info["goal"]`` at an episode's
  end) and takes the control metrics from :meth:`Scenario.evaluate`;
- ``tutor`` and ``random`` on a scenario without a tabular view run on the deep env too;
- the per-run files a session adds (``greedy.csv``, ``tracks.csv``, ...): :meth:`records`.

The tutor is not the scenario's: it is a plug-in, ``tutor._target_`` (any importable callable;
the other ``tutor.*`` keys are its arguments) returning a callable from one observation, as
the env returns it, to an action (:class:`ctrl_bench.tutors.TutorSpec`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import gymnasium as gym
import numpy as np
import pandas as pd

from ctrl_bench.run import records
from ctrl_bench.run.records import check_finite, raw  # noqa: F401 - the scenarios' helpers
from ctrl_bench.tutors import TutorSpec


def with_agent(result: dict, spec, Q: np.ndarray) -> dict:
    """A tabular session's raw result with its trained Q-table (``result["agent"]``, which the
    runner writes to ``sessions/agent_NNNN.npz``) where the run keeps agents
    (``save_model``) and the agent learns one (the tutor alone and random actions do not)."""
    from ctrl_bench.agents import tabular as tab

    rule = getattr(spec.agent, "rule", None)
    if spec.save_model and rule in tab.LEARNING_RULES:
        result["agent"] = {"kind": "qtable", "Q": Q.copy()}
    return result


@dataclass(frozen=True)
class Scenario:
    """Base class of every scenario; subclasses are frozen dataclasses of typed settings.

    Class attributes say what a scenario runs; methods a scenario does not support raise
    ``NotImplementedError`` and its :meth:`from_config` refuses the algorithm first.
    """

    mpql: ClassVar[bool] = False  # has the reward bounds (4.4) of mpQL's design
    # sessions of episodes (episodes.csv, control.csv, learning metrics); False: a scenario
    # whose sessions leave only its own records (:meth:`records`), e.g. a Monte Carlo study
    episodic: ClassVar[bool] = True
    extra_episode_columns: ClassVar[tuple[str, ...]] = ()  # raw columns after records.N_OUT
    # what the refusal of a tabular agent adds: how to get a tabular view of this problem
    tabular_hint: ClassVar[str] = ""
    # the deep env's actions are a Box (SAC, TD3); a scenario with both kinds makes it a field
    continuous = False
    # a user's own tabular agents run here (:meth:`run_agent`)
    user_agents: ClassVar[bool] = False

    @property
    def tabular(self) -> bool:
        """Whether tabular agents run here (:meth:`run_tabular`)."""
        return False

    @property
    def deep(self) -> bool:
        """Whether deep agents run here (:meth:`make_deep_env`, :meth:`evaluate`)."""
        return False

    @classmethod
    def from_config(cls, cfg: dict) -> Scenario:
        """Validate the scenario's keys of a composed config (a plain dict); the instance.

        :raises ConfigError: the first key whose value is not allowed
        """
        raise NotImplementedError

    def check_agent(self, cfg: dict) -> None:
        """Refuse an agent setting this scenario cannot run (e.g. an MLP on pixels)."""

    def make_tutor(self, tutor: TutorSpec):
        """The tutor, built in the session's process."""
        return tutor.build()

    def check_tutor(self, tutor, cfg: dict) -> None:
        """Refuse a built tutor this scenario cannot use (checked once, before any work; the
        deep env's action space is checked for every scenario by the config layer)."""

    # --- tabular agents -----------------------------------------------------------------------

    def run_tabular(self, spec, session: int, seed: np.random.SeedSequence, progress=None):
        """Train one session of a tabular agent; its raw arrays (:func:`raw`)."""
        raise NotImplementedError

    def run_agent(self, spec, session: int, seed: np.random.SeedSequence, progress=None):
        """Train one session of a user's tabular agent
        (:data:`ctrl_bench.agents.base.AGENT_PROTOCOL`); its raw arrays (:func:`raw`)."""
        raise NotImplementedError

    # --- deep agents (and the tutor or random policy where there is no tabular view) ---------

    def make_deep_env(self, steps: int):
        """The gymnasium env as the deep agents see it, episodes of at most ``steps`` steps;
        ``info["goal"]`` at the last step of an episode."""
        raise NotImplementedError

    def evaluation_steps(self, steps: int) -> int:
        """The step limit of the greedy rollout."""
        return steps

    def make_video_env(self, steps: int):
        """The deep agents' env drawing its frames (``render_mode="rgb_array"``), for
        ``ctrl-bench eval --video``; None: this scenario draws none."""
        return None

    def evaluate_table(self, spec, Q: np.ndarray) -> tuple[dict, np.ndarray] | None:
        """The greedy rollout of a saved Q-table (``ctrl-bench eval`` of a tabular run): its
        control metrics and record, as the run computed them after training; None: this
        scenario cannot replay it from the table alone."""
        return None

    def evaluate(self, act: Callable, env, steps: int, seed: int) -> tuple[dict, np.ndarray]:
        """Roll ``act`` (obs -> action) out once from a reset with ``seed``: the control metrics
        {k_s, e_s, J_greedy} and the record :meth:`records` writes (shape :meth:`traj_shape`)."""
        raise NotImplementedError

    # --- records ------------------------------------------------------------------------------

    def fits(self, saved: dict, spec) -> bool:
        """Whether a saved session's arrays fit this run (else it is trained again)."""
        if not {"out", "traj", "control"} <= set(saved):
            return False
        shape = self.traj_shape(spec.steps)
        return saved["out"].shape[0] == spec.episodes and saved["traj"].shape == shape

    def traj_shape(self, steps: int) -> tuple[int, int]:
        """Shape of a session's greedy record: by default the rollout (N + 1, 3)."""
        return (steps + 1, 3)

    def records(self, session: int, result: dict) -> dict[str, pd.DataFrame]:
        """The per-run files of one session beside episodes.csv and control.csv: by default the
        greedy rollout, ``greedy.csv``, and, when the session kept it, its first training
        episode, ``first_episode.csv``."""
        out = {"greedy.csv": records.trajectory_frame(session, result["traj"])}
        if "first" in result:
            out["first_episode.csv"] = records.trajectory_frame(session, result["first"])
        return out


@dataclass(frozen=True)
class Grid:
    """A Box observation discretised into uniform cells, one ``(low, high, n)`` per dimension;
    values outside [low, high] fall into the outermost cells.

    :param bounds: per observation dimension, (low, high, number of cells)
    """

    bounds: tuple[tuple[float, float, int], ...] = field(default_factory=tuple)

    @property
    def n_states(self) -> int:
        return int(np.prod([n for _, _, n in self.bounds]))

    def index(self, obs) -> int:
        """The flat cell index of an observation (row-major over the dimensions)."""
        s = 0
        for x, (lo, hi, n) in zip(np.asarray(obs, dtype=np.float64).ravel(), self.bounds,
                                  strict=True):  # fmt: skip
            if math.isnan(x):
                i = 0
            elif math.isinf(x):
                i = n - 1 if x > 0 else 0
            else:
                i = int(math.floor((x - lo) / (hi - lo) * n))
            s = s * n + min(max(i, 0), n - 1)
        return s


class GoalReturn(gym.Wrapper):
    """Any env with the goal condition the runner records: ``info["goal"]`` at an episode's
    last step, true when its return reached ``goal_return`` (false without one).

    Spaces, rewards, starts and ends are the wrapped env's own.

    :param env: the env
    :param goal_return: the return an episode must reach; None: no goal condition
    """

    def __init__(self, env, goal_return: float | None = None):
        super().__init__(env)
        self.goal_return = goal_return
        self._ret = 0.0

    def reset(self, *, seed=None, options=None):
        self._ret = 0.0
        return super().reset(seed=seed, options=options)

    def step(self, action):
        obs, r, terminated, truncated, info = self.env.step(action)
        self._ret += float(r)
        if terminated or truncated:
            info["goal"] = self.goal_return is not None and self._ret >= self.goal_return
        return obs, r, terminated, truncated, info
