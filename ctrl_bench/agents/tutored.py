"""Tutored exploration for stable-baselines3's off-policy algorithms (thesis 5.3, eq. 5.10).

:class:`TutoredExploration` is a mixin over ``OffPolicyAlgorithm``: it overrides the one hook
that DQN, SAC, TD3 and sb3-contrib's QR-DQN share, ``_sample_action``. At a training step, with
probability omega the action is the tutor's (on a ``Box`` action space its vector clipped to the
space), otherwise the algorithm's own exploration: DQN's and QR-DQN's epsilon-greedy, SAC's
sampling from its stochastic policy, TD3's deterministic action plus noise. Who acted is kept in
``last_source`` (the tabular agents' codes) for the per-episode records. ``predict`` is the
algorithm's own: the tutor never acts with ``deterministic=True``. With omega = 0 the tutor is
never called and no extra random number is drawn, so each class with omega = 0 is its
untutored algorithm (``algo=sac`` is :class:`CTSAC` with omega = 0).

The tutor is any callable from one observation, as the env returns it, to an action, like
``predict``: an ``int`` on a ``Discrete`` space, a vector on a ``Box`` one.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
from gymnasium import spaces
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, SAC, TD3
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR
from ctrl_bench.run.protocol import WARMUP, who_acts


class TutoredExploration:
    """Mixin, listed before an ``OffPolicyAlgorithm`` subclass: with probability omega a
    training step's action is the tutor's, eq. (5.10) with epsilon^c = 0.

    :param policy: as for the algorithm
    :param env: as for the algorithm (one environment)
    :param tutor: callable from one raw observation to an action; needed when ``omega > 0``
    :param omega: probability of the tutor's action at a training step
    :param kwargs: every other argument of the algorithm
    """

    def __init__(
        self,
        policy,
        env,
        tutor: Callable | None = None,
        omega: float = 0.0,
        **kwargs,
    ):
        if not 0.0 <= omega <= 1.0:
            raise ValueError(f"omega={omega} must lie in [0, 1]")
        if omega > 0.0 and tutor is None:
            raise ValueError("omega > 0 needs a tutor")
        self.tutor = tutor
        self.omega = float(omega)
        self.last_source = SRC_GREEDY  # who chose the last training action (tabular codes)
        super().__init__(policy, env, **kwargs)
        if getattr(self, "n_envs", 1) != 1:  # no env (``load`` without one): checked later
            raise ValueError(f"{type(self).__name__} records who acted per step: one env only")

    def _sample_action(self, learning_starts, action_noise=None, n_envs=1):
        # eq. (5.10) with epsilon^c = 0: the tutor with probability omega, else the algorithm's
        # own exploration (the protocol the fast engine follows too). SB3 draws its exploration
        # from numpy's global RNG (seeded by its seed); so do the coins, each only when needed.
        who = who_acts(np.random.rand, self.num_timesteps, learning_starts, self.omega,
                       self._epsilon())  # fmt: skip
        if who == WARMUP:  # SB3's warm-up of uniform random actions
            self.last_source = SRC_RANDOM
            return super()._sample_action(learning_starts, action_noise, n_envs)
        self.last_source = who
        if who == SRC_TUTOR:
            return self._tutor_action(self._last_obs[0])
        if who == SRC_RANDOM:  # epsilon's random action, as DQN.predict draws it
            action = np.array([self.action_space.sample()])
            return action, action
        return self._own_action(learning_starts, action_noise, n_envs)

    def _epsilon(self) -> float | None:
        """The probability of a random action of an epsilon-greedy algorithm; None: the
        algorithm explores its own way (SAC's sampling, TD3's noise)."""
        return None

    def _tutor_action(self, obs) -> tuple[np.ndarray, np.ndarray]:
        """(the env's action, the replay buffer's action) of the tutor on one observation."""
        a = self.tutor(obs)
        space = self.action_space
        if isinstance(space, spaces.Box):
            u = np.asarray(a, dtype=space.dtype).reshape(space.shape)
            action = np.clip(u, space.low, space.high)[None]
            return action, self.policy.scale_action(action)  # the buffer holds [-1, 1] actions
        action = np.array([int(a)])
        return action, action

    def _own_action(self, learning_starts, action_noise, n_envs):
        """The algorithm's own exploration (SAC's sampling, TD3's noise), by the agent."""
        return super()._sample_action(learning_starts, action_noise, n_envs)


class EpsilonGreedyTutoring(TutoredExploration):
    """The mixin on a Q-learner with epsilon-greedy exploration (DQN, QR-DQN): its own
    exploration is recorded as a random action or a greedy one."""

    def _epsilon(self) -> float:
        return self.exploration_rate  # DQN's schedule, updated by DQN._on_step

    def _own_action(self, learning_starts, action_noise, n_envs):
        action, _ = self.policy.predict(self._last_obs, deterministic=True)  # as DQN.predict
        return action, action


class CTSAC(TutoredExploration, SAC):
    """SAC whose exploration hands the action to a control tutor with probability omega.

    :param tutor: callable from one raw observation to an action vector (clipped to the space)
    :param omega: probability of the tutor's action at a training step
    :param kwargs: every :class:`stable_baselines3.SAC` argument
    """


class CTTD3(TutoredExploration, TD3):
    """TD3 whose exploration hands the action to a control tutor with probability omega; the
    tutor's action is taken as it is (no exploration noise on it).

    :param tutor: callable from one raw observation to an action vector (clipped to the space)
    :param omega: probability of the tutor's action at a training step
    :param kwargs: every :class:`stable_baselines3.TD3` argument
    """


class CTQRDQN(EpsilonGreedyTutoring, QRDQN):
    """QR-DQN (sb3-contrib) whose exploration hands the action to a control tutor with
    probability omega; epsilon-greedy otherwise, as QR-DQN explores.

    :param tutor: callable from one raw observation to a discrete action
    :param omega: probability of the tutor's action at a training step
    :param kwargs: every :class:`sb3_contrib.QRDQN` argument
    """


@functools.cache
def tutored_class(cls: type) -> type:
    """The tutored class of an off-policy stable-baselines3 class: ``cls`` itself when it is
    tutored already, else ``CT<Name>``, the mixin over it (its epsilon-greedy form over DQN's
    family). Made once per class, in the process that trains it.

    :raises TypeError: ``cls`` is not an ``OffPolicyAlgorithm``
    """
    if isinstance(cls, type) and issubclass(cls, TutoredExploration):
        return cls
    if not (isinstance(cls, type) and issubclass(cls, OffPolicyAlgorithm)):
        raise TypeError(f"{cls!r} is not an off-policy stable-baselines3 algorithm class")
    mixin = EpsilonGreedyTutoring if issubclass(cls, (DQN, QRDQN)) else TutoredExploration
    return type(f"CT{cls.__name__}", (mixin, cls), {"__module__": cls.__module__,
                "__doc__": f"{cls.__name__} with tutored exploration (eq. 5.10)."})  # fmt: skip


def untutored(cls: type) -> type:
    """The stable-baselines3 class under a tutored one (``CTDQN`` -> ``DQN``): the first class
    of its method order that is not the mixin's (whose signature names the arguments)."""
    return next(c for c in cls.__mro__ if not issubclass(c, TutoredExploration))
