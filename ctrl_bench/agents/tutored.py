"""Tutored exploration for stable-baselines3's off-policy algorithms (thesis 5.3, eq. 5.10).

:class:`TutoredExploration` is a mixin over ``OffPolicyAlgorithm``: it overrides the one hook
that DQN, SAC, TD3 and sb3-contrib's QR-DQN share, ``_sample_action``. At a training step, in
each env with probability omega the action is the tutor's (on a ``Box`` action space its vector
clipped to the space), otherwise the algorithm's own exploration: DQN's and QR-DQN's
epsilon-greedy, SAC's sampling from its stochastic policy, TD3's deterministic action plus
noise. Who acted in each env is kept in ``last_source`` (an array of the tabular agents' codes,
one per env) for the per-episode records. ``predict`` is the algorithm's own: the tutor never
acts with ``deterministic=True``. With omega = 0 the tutor is never called and no extra random
number is drawn, so each class with omega = 0 is its untutored algorithm, at any number of envs
(``algo=sac`` is :class:`CTSAC` with omega = 0).

The tutor is any callable from one env's observation, as that env returns it (a dict of arrays
on a ``Dict`` observation space, before any ``VecNormalize``), to an action, like ``predict``:
an ``int`` on a ``Discrete`` space, a vector on a ``Box`` one. A tutor with the attribute
``batched = True`` is called once per step instead, on the observations of all envs (arrays
with a first axis of ``n_envs``, or a dict of them), and returns one action per env.
"""

from __future__ import annotations

import functools
import numbers
from collections.abc import Callable

import numpy as np
from gymnasium import spaces
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, SAC, TD3
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR
from ctrl_bench.run.protocol import WARMUP, who_acts


def check_omega(omega) -> float:
    """omega as a float, or a ValueError: a real number in [0, 1], not a bool (``True`` would
    read as 1, a tutor acting at every step, where a flag was meant).

    :param omega: the probability of the tutor's action at a training step
    :return: ``float(omega)``
    """
    if isinstance(omega, (bool, np.bool_)) or not isinstance(omega, numbers.Real):
        raise ValueError(f"omega={omega!r} must be a real number in [0, 1], not a {type(omega)}")
    if not 0.0 <= omega <= 1.0:  # NaN fails too
        raise ValueError(f"omega={omega} must lie in [0, 1]")
    return float(omega)


class TutoredExploration:
    """Mixin, listed before an ``OffPolicyAlgorithm`` subclass: with probability omega a
    training step's action in an env is the tutor's, eq. (5.10) with epsilon^c = 0.

    Any number of envs: the tutor's coin is drawn per env per step (from numpy's global RNG, in
    env order, only when omega > 0); the envs it leaves to the algorithm share the algorithm's
    own exploration as the stock class draws it (one epsilon coin per step for DQN's family,
    as ``DQN.predict`` draws it; SAC's sampling and TD3's noise for the whole batch), so that
    with one env the draws are those of :func:`ctrl_bench.run.protocol.who_acts` and with
    omega = 0 those of the stock class. ``last_source[i]`` is who acted in env ``i``.

    The tutor receives each env's own observation: row ``i`` of the batch (each key's row ``i``
    on a ``Dict`` observation space, e.g. with ``HerReplayBuffer``), as the env returned it:
    under ``VecNormalize`` the raw observation (``_last_original_obs``), not the normalised
    one the networks see. It gets a copy, so that it cannot alter what the replay buffer
    stores. A tutor with ``batched = True`` is called once for all envs (the whole batch) at a
    step where any env's coin chose it, and returns ``n_envs`` actions (a first axis of
    ``n_envs``); the actions of the envs it did not win are dropped.

    Each tutor output is checked before it acts: a NaN or infinite value, a non-integer on a
    ``Discrete`` (or ``MultiDiscrete``) space, an action outside a discrete space or of
    another shape than the space's (axes of length one aside: a scalar fits a one-element
    ``Box``) raise a ValueError naming the output and the action space, from the tutor's first
    such call, before the step is taken. A finite action outside a ``Box`` is clipped to it.

    :param policy: as for the algorithm
    :param env: as for the algorithm (any number of envs, a ``VecNormalize`` too)
    :param args: the algorithm's other positional arguments (``learning_rate``, ...), as the
        stock class takes them
    :param tutor: callable from one env's raw observation to an action (or, with ``batched =
        True``, from all envs' to one action per env); needed when ``omega > 0``;
        keyword-only
    :param omega: probability of the tutor's action at a training step, a real number in
        [0, 1]; keyword-only
    :param tutor_use: another way of using the tutor than omega's coin
        (:class:`ctrl_bench.agents.tutor_use.TutorUse`: decay, jump-start, a budget,
        prefilling); None: the coin; keyword-only
    :param kwargs: every other argument of the algorithm
    """

    def __init__(
        self,
        policy,
        env,
        *args,
        tutor: Callable | None = None,
        omega: float = 0.0,
        tutor_use=None,
        **kwargs,
    ):
        omega = check_omega(omega)
        if tutor is not None and not callable(tutor):
            raise ValueError(f"tutor={tutor!r} is not callable (an observation -> an action)")
        if omega > 0.0 and tutor is None:
            raise ValueError("omega > 0 needs a tutor")
        if tutor_use is not None and tutor is None:
            raise ValueError(f"tutor_use={tutor_use.name} needs a tutor")
        self.tutor = tutor
        self.omega = omega
        self.tutor_use = tutor_use
        super().__init__(policy, env, *args, **kwargs)
        # who chose the last training action in each env (tabular codes); no env (``load``
        # without one): one, until the first step says how many
        self.last_source = np.full(getattr(self, "n_envs", None) or 1, SRC_GREEDY)

    def _sample_action(self, learning_starts, action_noise=None, n_envs=1):
        # eq. (5.10) with epsilon^c = 0: the tutor with probability omega, else the algorithm's
        # own exploration (the protocol the fast engine follows too). SB3 draws its exploration
        # from numpy's global RNG (seeded by its seed); so do the coins, each only when needed:
        # the tutor's per env (none at omega = 0), then, for the envs it left, epsilon's
        coin, t, use = np.random.rand, self.num_timesteps, self.tutor_use
        if use is None:
            first = [who_acts(coin, t, learning_starts, self.omega, None) for _ in range(n_envs)]
        else:  # another way of using the tutor decides, per env, in place of omega's coin
            first = [who_acts(coin, t, learning_starts, self.omega, None, self._decider(i))
                     for i in range(n_envs)]  # fmt: skip
            for _ in range(sum(f == SRC_TUTOR for f in first)):
                use.acted()
        if first[0] == WARMUP:  # SB3's warm-up of uniform random actions
            self.last_source = np.full(n_envs, SRC_RANDOM)
            return super()._sample_action(learning_starts, action_noise, n_envs)
        tutored = np.array(first) == SRC_TUTOR
        source = np.full(n_envs, SRC_TUTOR)
        if not tutored.all():  # drawn for the whole batch, as the stock class draws it
            who = who_acts(coin, t, learning_starts, 0.0, self._epsilon())
            action, buffer_action = self._own_action(who, learning_starts, action_noise, n_envs)
            source[~tutored] = who
        if tutored.any():
            mine = self._tutor_actions(tutored)
            mine_buffer = self.policy.scale_action(mine) if self._box else mine
            if tutored.all():
                action, buffer_action = mine, mine_buffer
            else:
                action, buffer_action = action.copy(), buffer_action.copy()
                action[tutored], buffer_action[tutored] = mine, mine_buffer
        self.last_source = source  # a fresh array: a reader may keep the last one
        return action, buffer_action

    def _decider(self, i: int):
        """Env ``i``'s tutor_use decision at this step, as a call (the agent's Q-values at its
        observation computed only where the strategy reads them)."""
        use = self.tutor_use
        q = None
        if use.needs_q:
            q = lambda: self._q_values(i)  # noqa: E731
        return lambda: use.decide(i, np.random.rand, self.num_timesteps, q)

    def _q_values(self, i: int) -> np.ndarray:
        """The agent's Q-values at env ``i``'s observation (DQN's family)."""
        import torch

        obs = _rows(self._last_obs, slice(i, i + 1))
        with torch.no_grad():
            tensor, _ = self.policy.obs_to_tensor(obs)
            return self.policy.q_net(tensor).cpu().numpy()[0]

    def _store_transition(self, replay_buffer, buffer_action, new_obs, reward, dones, infos):
        if self.tutor_use is not None:  # the strategy follows each env's episode
            raw = reward
            if self._vec_normalize_env is not None:
                raw = self._vec_normalize_env.get_original_reward()
            for i, done in enumerate(dones):
                self.tutor_use.stepped(i, float(np.asarray(raw).reshape(-1)[i]), bool(done))
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def _epsilon(self) -> float | None:
        """The probability of a random action of an epsilon-greedy algorithm; None: the
        algorithm explores its own way (SAC's sampling, TD3's noise)."""
        return None

    def _own_action(self, who, learning_starts, action_noise, n_envs):
        """The algorithm's own exploration for all envs (SAC's sampling, TD3's noise), by the
        agent: (the env's actions, the replay buffer's actions).

        :param who: ``SRC_GREEDY`` here (``SRC_RANDOM``: epsilon's coin, DQN's family)
        """
        return super()._sample_action(learning_starts, action_noise, n_envs)

    @property
    def _box(self) -> bool:
        return isinstance(self.action_space, spaces.Box)

    def _raw_obs(self):
        """The envs' observations as they returned them: before ``VecNormalize``, when the env
        is wrapped in one (its ``_last_original_obs``, kept by SB3 for the replay buffer)."""
        if self._vec_normalize_env is not None:
            return self._last_original_obs
        return self._last_obs

    def _tutor_actions(self, tutored: np.ndarray) -> np.ndarray:
        """The tutor's env actions in the envs of the mask ``tutored``: an array of
        ``(tutored.sum(), *action_space.shape)``, each checked (:meth:`_checked`)."""
        obs = self._raw_obs()
        if getattr(self.tutor, "batched", False):
            return self._checked(self.tutor(_rows(obs, slice(None))), len(tutored))[tutored]
        return np.stack([self._checked(self.tutor(_rows(obs, i))) for i in np.flatnonzero(tutored)])

    def _checked(self, a, n: int | None = None) -> np.ndarray:
        """A tutor's output as an action of the space (a Box's clipped to it), or a ValueError
        naming the output and the space.

        :param a: the tutor's output
        :param n: the number of envs of a batched tutor's output (its first axis); None: one
            env's action
        :return: an array of ``action_space.shape`` (``(n, *shape)`` with ``n``)
        """
        space = self.action_space
        shape = space.shape if n is None else (n, *space.shape)

        def refuse(why: str):
            who = "the tutor's action" if n is None else f"the batched tutor's {n} actions"
            raise ValueError(f"{who} {a!r} {why}, on the action space {space}")

        try:
            given = np.asarray(a)
        except (TypeError, ValueError):  # a ragged list
            given = np.asarray(None)
        if given.dtype.kind not in "biuf":  # None, a string, an object
            refuse("is not a number or an array of numbers")
        x = given.astype(np.float64)
        if n is not None and (x.ndim == 0 or x.shape[0] != n):  # an env's action per row
            refuse(f"has no first axis of {n} (one action per env)")
        if _squeezed(x.shape) != _squeezed(shape):  # axes of length one aside
            refuse(f"has the shape {x.shape}, not {shape}")
        if not np.isfinite(x).all():
            refuse("is NaN or infinite")
        x = x.reshape(shape)
        if isinstance(space, spaces.Box):
            # clipped in float64, then cast: the same numbers as a cast, then a clip (the
            # bounds are of the space's dtype), without a huge value overflowing the cast
            return np.clip(x, space.low, space.high).astype(space.dtype)
        if given.dtype.kind == "b" and not isinstance(space, spaces.MultiBinary):
            refuse("is a bool, not an integer")
        if (x != np.round(x)).any():
            refuse("is not an integer")
        action = x.astype(space.dtype)
        rows = action if n is not None else action[None]
        if not all(space.contains(row) for row in rows):
            refuse("lies outside the space")
        return action


def _rows(obs, i):
    """A copy of the observations' row(s) ``i`` (each key's on a dict)."""
    return {k: v[i].copy() for k, v in obs.items()} if isinstance(obs, dict) else obs[i].copy()


def _squeezed(shape: tuple) -> tuple:
    return tuple(d for d in shape if d != 1)


class EpsilonGreedyTutoring(TutoredExploration):
    """The mixin on a Q-learner with epsilon-greedy exploration (DQN, QR-DQN): its own
    exploration is recorded as a random action or a greedy one."""

    def _epsilon(self) -> float:
        return self.exploration_rate  # DQN's schedule, updated by DQN._on_step

    def _own_action(self, who, learning_starts, action_noise, n_envs):
        if who == SRC_RANDOM:  # epsilon's random actions, as DQN.predict draws them
            action = np.array([self.action_space.sample() for _ in range(n_envs)])
        else:  # the greedy actions, as DQN.predict takes them
            action, _ = self.policy.predict(self._last_obs, deterministic=True)
        return action, action


class CTSAC(TutoredExploration, SAC):
    """SAC whose exploration hands the action to a control tutor with probability omega.

    :param tutor: callable from one env's raw observation to an action vector (clipped to the
        space); keyword-only
    :param omega: probability of the tutor's action at a training step; keyword-only
    :param kwargs: every :class:`stable_baselines3.SAC` argument (positional ones as SAC
        takes them)
    """


class CTTD3(TutoredExploration, TD3):
    """TD3 whose exploration hands the action to a control tutor with probability omega; the
    tutor's action is taken as it is (no exploration noise on it).

    :param tutor: callable from one env's raw observation to an action vector (clipped to the
        space); keyword-only
    :param omega: probability of the tutor's action at a training step; keyword-only
    :param kwargs: every :class:`stable_baselines3.TD3` argument (positional ones as TD3
        takes them)
    """


class CTQRDQN(EpsilonGreedyTutoring, QRDQN):
    """QR-DQN (sb3-contrib) whose exploration hands the action to a control tutor with
    probability omega; epsilon-greedy otherwise, as QR-DQN explores.

    :param tutor: callable from one env's raw observation to a discrete action; keyword-only
    :param omega: probability of the tutor's action at a training step; keyword-only
    :param kwargs: every :class:`sb3_contrib.QRDQN` argument (positional ones as QR-DQN
        takes them)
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
