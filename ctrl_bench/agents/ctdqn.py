"""CT-DQN (thesis Section 5.3): stable-baselines3's DQN with tutor-aware exploration.

During training each action follows eq. (5.10) with epsilon^c = 0: with probability omega the
tutor's action g(x) on the raw observation, otherwise the usual epsilon-greedy choice of DQN.
Plain DQN is this class with omega = 0 (the tutor is then never called), so both run the same
code. ``predict`` is DQN's own: the tutor never acts in evaluation (``deterministic=True``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import polyak_update

from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR


class CTDQN(DQN):
    """DQN whose exploration hands the action to a control tutor with probability omega.

    :param policy: as for :class:`stable_baselines3.DQN`
    :param env: as for :class:`stable_baselines3.DQN` (one environment)
    :param tutor: callable from one raw observation to a discrete action, like ``predict``;
        needed when ``omega > 0``
    :param omega: probability of the tutor's action at a training step, eq. (5.10)
    :param kwargs: every other :class:`stable_baselines3.DQN` argument
    """

    def __init__(
        self,
        policy,
        env,
        tutor: Callable[[np.ndarray], int] | None = None,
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
        if self.n_envs != 1:
            raise ValueError("CTDQN records who acted per step and supports one env only")

    def _sample_action(self, learning_starts, action_noise=None, n_envs=1):
        if self.num_timesteps < learning_starts:  # SB3's warm-up of random actions
            self.last_source = SRC_RANDOM
            return super()._sample_action(learning_starts, action_noise, n_envs)
        obs = self._last_obs
        # eq. (5.10) with epsilon^c = 0: the tutor with probability omega ...
        # SB3 draws its exploration from numpy's global RNG, seeded by its seed; so do we.
        if self.omega > 0.0 and np.random.rand() < self.omega:  # noqa: NPY002
            action = np.array([int(self.tutor(obs[0]))])
            self.last_source = SRC_TUTOR
        # ... else DQN's epsilon-greedy, as DQN.predict does it
        elif np.random.rand() < self.exploration_rate:  # noqa: NPY002
            action = np.array([self.action_space.sample()])
            self.last_source = SRC_RANDOM
        else:
            action, _ = self.policy.predict(obs, deterministic=True)
            self.last_source = SRC_GREEDY
        return action, action


class EpisodeTargetUpdate(BaseCallback):
    """Copy the online Q-network into the target network at the end of every episode (A.1).

    Use with ``target_update_interval`` larger than the run, so that SB3's own step-based
    update never fires.
    """

    def _on_step(self) -> bool:
        if self.locals["dones"][0]:
            m = self.model
            polyak_update(m.q_net.parameters(), m.q_net_target.parameters(), 1.0)
            polyak_update(m.batch_norm_stats, m.batch_norm_stats_target, 1.0)
        return True


class EpisodeRecorder(BaseCallback):
    """Per-episode records (return, length, goal, who acted) and the stopping rule.

    The env reports the episode's goal condition in ``info["goal"]`` at its last step.
    Training stops after ``episodes`` episodes; ``on_episode(e, recorder)`` runs after each
    (for the greedy snapshot, progress, and the NaN check).

    :param episodes: E, the number of episodes to train
    :param n_sources: number of action-source codes counted per episode
    """

    def __init__(self, episodes: int, n_sources: int, on_episode=None):
        super().__init__()
        self.episodes = episodes
        self.on_episode = on_episode
        self.out = np.zeros((episodes, 3 + n_sources))
        self.e = 0
        self._ret = 0.0
        self._len = 0
        self._counts = np.zeros(n_sources)

    def _on_step(self) -> bool:
        self._ret += float(self.locals["rewards"][0])
        self._len += 1
        self._counts[self.model.last_source] += 1
        if not self.locals["dones"][0]:
            return True
        info = self.locals["infos"][0]
        self.out[self.e, :3] = self._ret, self._len, float(info.get("goal", False))
        self.out[self.e, 3:] = self._counts
        self.e += 1
        self._ret, self._len = 0.0, 0
        self._counts[:] = 0
        if self.on_episode is not None:
            self.on_episode(self.e, self)
        return self.e < self.episodes
