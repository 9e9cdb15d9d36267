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

from ctrl_bench import records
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
    :param on_episode: called as ``on_episode(e, recorder)`` after episode e (1-based)
    """

    def __init__(self, episodes: int, on_episode=None):
        super().__init__()
        self.episodes = episodes
        self.on_episode = on_episode
        self.out = records.empty(episodes)  # one row per episode: records.OUT
        self.e = 0
        self._ret = 0.0
        self._len = 0
        self._counts = np.zeros(records.N_OUT - records.SOURCES)

    def _on_step(self) -> bool:
        self._ret += float(self.locals["rewards"][0])
        self._len += 1
        self._counts[self.model.last_source] += 1
        if not self.locals["dones"][0]:
            return True
        info = self.locals["infos"][0]
        row = self.out[self.e]
        row[records.RETURN], row[records.LENGTH] = self._ret, self._len
        row[records.GOAL] = float(info.get("goal", False))
        row[records.SOURCES : records.N_OUT] = self._counts
        self.e += 1
        self._ret, self._len = 0.0, 0
        self._counts[:] = 0
        if self.on_episode is not None:
            self.on_episode(self.e, self)
        return self.e < self.episodes


# --- checkpoints: resume a session mid-way with the records an uninterrupted run would give --


def training_state(model: DQN, env) -> dict:
    """Everything a CT-DQN session's future depends on, taken between two steps: weights,
    optimiser, replay buffer, counters, every RNG (numpy's global one draws the exploration and
    the minibatches), and the track generator's state before the reset that began the current
    episode (``env.rng_state``; the env is rebuilt from it, so checkpoints sit at episode starts).
    """
    import random

    import torch

    rb = model.replay_buffer
    buffer = {k: v for k, v in vars(rb).items() if isinstance(v, np.ndarray)}
    return {
        "policy": model.policy.state_dict(),
        "optimizer": model.policy.optimizer.state_dict(),
        "buffer": buffer,
        "buffer_pos": (rb.pos, rb.full),
        "counters": {
            k: getattr(model, k)
            for k in ("num_timesteps", "_n_calls", "_n_updates", "_episode_num")
        },
        "rng": {
            "numpy": np.random.get_state(),  # noqa: NPY002
            "torch": torch.get_rng_state(),
            "python": random.getstate(),
            "action_space": model.action_space.np_random.bit_generator.state,
        },
        "env_rng": env.rng_state,
    }


def restore_training_state(model: DQN, env, state: dict) -> None:
    """Inverse of :func:`training_state` on a freshly built model and env of the same config:
    replays the reset that began the checkpoint's episode, then restores every RNG."""
    import random

    import torch

    model.policy.load_state_dict(state["policy"])
    model.policy.optimizer.load_state_dict(state["optimizer"])
    rb = model.replay_buffer
    for k, v in state["buffer"].items():
        getattr(rb, k)[...] = v
    rb.pos, rb.full = state["buffer_pos"]
    for k, v in state["counters"].items():
        setattr(model, k, v)
    if state["env_rng"] is None:
        raise ValueError("checkpoint taken before the first episode ended: cannot restore")
    env.restore_rng(state["env_rng"])
    vec = model.get_env()
    obs, _ = vec.envs[0].reset()  # the same track, generated afresh
    model._last_obs = obs[None]
    model._last_episode_starts = np.ones((1,), dtype=bool)
    rng = state["rng"]
    np.random.set_state(rng["numpy"])  # noqa: NPY002
    torch.set_rng_state(rng["torch"])
    random.setstate(rng["python"])
    model.action_space.np_random.bit_generator.state = rng["action_space"]


class Checkpoint(BaseCallback):
    """Save the session every ``every`` episodes, at the first step boundary after the episode's
    last transition is stored and trained on (the start of the next rollout).

    :param save: called with the :func:`training_state` dict
    :param recorder: the session's :class:`EpisodeRecorder` (episode count)
    :param env: the training env (its ``rng_state``)
    """

    def __init__(self, every: int, save: Callable[[dict], None], recorder, env):
        super().__init__()
        self.every, self.save, self.recorder, self.env = every, save, recorder, env
        self._saved = recorder.e

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        e = self.recorder.e
        if e > self._saved and e % self.every == 0 and e < self.recorder.episodes:
            self.save(training_state(self.model, self.env))
            self._saved = e
