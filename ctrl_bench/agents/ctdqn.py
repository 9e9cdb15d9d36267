"""CT-DQN (thesis Section 5.3) on stable-baselines3, and what every tutored off-policy
session of the reference engine shares: the per-episode records, A.1's target copy at each
episode end, and the checkpoints.

During training each action follows eq. (5.10) with epsilon^c = 0: with probability omega the
tutor's action g(x) on the raw observation, otherwise the usual epsilon-greedy choice of DQN
(:mod:`ctrl_bench.agents.tutored`, the mixin that SAC, TD3 and QR-DQN share). Plain DQN is this
class with omega = 0 (the tutor is then never called), so both run the same code. ``predict``
is DQN's own: the tutor never acts in evaluation (``deterministic=True``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import polyak_update

from ctrl_bench.agents.tutored import EpsilonGreedyTutoring
from ctrl_bench.run import records
from ctrl_bench.run.protocol import EpisodeTally


class CTDQN(EpsilonGreedyTutoring, DQN):
    """DQN whose exploration hands the action to a control tutor with probability omega
    (:class:`ctrl_bench.agents.tutored.TutoredExploration` on DQN).

    :param policy: as for :class:`stable_baselines3.DQN`
    :param env: as for :class:`stable_baselines3.DQN` (any number of envs)
    :param tutor: callable from one env's raw observation to a discrete action, like
        ``predict`` (or ``batched = True``: from all envs' to one action per env); needed
        when ``omega > 0``; keyword-only
    :param omega: probability of the tutor's action at a training step, eq. (5.10), a real
        number in [0, 1]; keyword-only
    :param kwargs: every other :class:`stable_baselines3.DQN` argument (positional ones as
        DQN takes them: ``CTDQN("MlpPolicy", env, 5e-3)`` is DQN's learning rate)
    """


class EpisodeTargetUpdate(BaseCallback):
    """Copy the online Q-network into the target network at the end of every episode (A.1).

    Use with ``target_update_interval`` larger than the run, so that SB3's own step-based
    update never fires. With several envs the copy follows any env's episode end (once a
    step, however many end at it).
    """

    def _on_step(self) -> bool:
        if np.any(self.locals["dones"]):
            m = self.model
            online, target = (
                (m.q_net, m.q_net_target)
                if hasattr(m, "q_net")
                else (m.quantile_net, m.quantile_net_target)
            )  # QR-DQN's nets have other names
            polyak_update(online.parameters(), target.parameters(), 1.0)
            polyak_update(m.batch_norm_stats, m.batch_norm_stats_target, 1.0)
        return True


class EpisodeRecorder(BaseCallback):
    """Per-episode records (return, length, goal, who acted) and the stopping rule.

    The env reports the episode's goal condition in ``info["goal"]`` at its last step.
    Training stops after ``episodes`` episodes; ``on_episode(e, recorder)`` runs after each
    (for the greedy snapshot, progress, and the NaN check). With several envs every env's
    episodes are recorded, one row per finished episode in the order they finish (envs that
    finish at the same step in env order), and ``env_index[r]`` is the env of row ``r``; who
    acted is read per env from the model's ``last_source``.

    :param episodes: E, the number of episodes to train
    :param on_episode: called as ``on_episode(e, recorder)`` after episode e (1-based)
    """

    def __init__(self, episodes: int, on_episode=None):
        super().__init__()
        self.episodes = episodes
        self.on_episode = on_episode
        self.tally = EpisodeTally(episodes)  # one row per episode: records.OUT
        self.env_index = np.zeros(episodes, dtype=np.int64)  # the env of each row
        # each env's running episode: with one env the table's own tally (as the reference
        # engine's checkpoints read it), with more one each, closed into the table
        self._running: list[EpisodeTally] = [self.tally]

    @property
    def out(self):
        return self.tally.out

    @property
    def e(self) -> int:
        return self.tally.e

    def _init_callback(self) -> None:
        n = self.training_env.num_envs
        if len(self._running) != n:  # a first learn, or other envs: episodes begin afresh
            self._running = [self.tally] if n == 1 else [EpisodeTally(0) for _ in range(n)]

    def _on_step(self) -> bool:
        dones, rewards, infos = self.locals["dones"], self.locals["rewards"], self.locals["infos"]
        sources = np.broadcast_to(self.model.last_source, np.shape(dones))  # an int reads too
        for i, running in enumerate(self._running):
            running.step(rewards[i], sources[i])
        for i in np.flatnonzero(dones):
            if self.e >= self.episodes:  # two envs ended at the E-th episode's step
                break
            self._close(i, infos[i].get("goal", False))
            if self.on_episode is not None:
                self.on_episode(self.e, self)
        return self.e < self.episodes

    def _close(self, i: int, goal) -> None:
        """Env ``i``'s running episode into the next row of the table."""
        running, table = self._running[i], self.tally
        if running is not table:  # the table's tally closes it, from env i's running sums
            table.ret, table.length, table.counts[:] = running.ret, running.length, running.counts
            running.ret, running.length = 0.0, 0
            running.counts[:] = 0
        self.env_index[table.e] = i
        table.close(goal)

    def frame(self, env: bool = False):
        """The episodes recorded so far as the rows of ``episodes.csv`` (a pandas DataFrame:
        return, length, goal, tutor_share, random_share, explore_share).

        :param env: add the column ``env``, the env index of each episode (not a column of
            ``episodes.csv``)
        """
        frame = records.episodes_frame(0, self.out[: self.e]).drop(columns="session")
        if env:
            frame["env"] = self.env_index[: self.e]
        return frame


# --- checkpoints: resume a session mid-way with the records an uninterrupted run would give --


ACTOR_CRITIC_OPTIMIZERS = ("actor.optimizer", "critic.optimizer", "ent_coef_optimizer")


def _attr(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part, None)
    return obj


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
    if hasattr(model, "actor"):  # SAC / TD3: an optimizer per network, SAC's entropy coefficient
        optimizers = {k: _attr(model, k) for k in ACTOR_CRITIC_OPTIMIZERS}
        extra = {"optimizers": {k: o.state_dict() for k, o in optimizers.items() if o is not None}}
        if getattr(model, "log_ent_coef", None) is not None:
            extra["log_ent_coef"] = model.log_ent_coef.detach().clone()
    else:  # DQN / QR-DQN
        extra = {"optimizer": model.policy.optimizer.state_dict()}
    return {
        "policy": model.policy.state_dict(),
        **extra,
        "buffer": buffer,
        "buffer_pos": (rb.pos, rb.full),
        "counters": {
            k: getattr(model, k)
            for k in (
                "num_timesteps",
                "_n_calls",
                "_n_updates",
                "_episode_num",
                "exploration_rate",
                "_current_progress_remaining",
            )  # fmt: skip
            if hasattr(model, k)  # _n_calls, exploration_rate: DQN's family only
        },
        "rng": {
            "numpy": np.random.get_state(),  # noqa: NPY002
            "torch": torch.get_rng_state(),
            "python": random.getstate(),
            "action_space": model.action_space.np_random.bit_generator.state,
        },
        "env_rng": env.rng_state,
        # another way of using the tutor (tutor_use): its budget, horizon, episode counters
        **({"tutor_use": model.tutor_use.state()} if getattr(model, "tutor_use", None) else {}),
    }


def restore_training_state(model: DQN, env, state: dict) -> None:
    """Inverse of :func:`training_state` on a freshly built model and env of the same config:
    replays the reset that began the checkpoint's episode, then restores every RNG."""
    import random

    import torch

    model.policy.load_state_dict(state["policy"])
    if "optimizer" in state:
        model.policy.optimizer.load_state_dict(state["optimizer"])
    for k, v in state.get("optimizers", {}).items():
        _attr(model, k).load_state_dict(v)
    if "log_ent_coef" in state:
        with torch.no_grad():
            model.log_ent_coef.copy_(state["log_ent_coef"])
    rb = model.replay_buffer
    for k, v in state["buffer"].items():
        getattr(rb, k)[...] = v
    rb.pos, rb.full = state["buffer_pos"]
    if "tutor_use" in state and getattr(model, "tutor_use", None) is not None:
        model.tutor_use.restore(state["tutor_use"])
    for k, v in state["counters"].items():
        setattr(model, k, v)
    if hasattr(model, "exploration_schedule") and "exploration_rate" not in state["counters"]:
        # a checkpoint written before exploration_rate was saved: the rate the step after it
        # used (our schedules are constant); a fresh model's 0.0 would skip one draw's epsilon
        model.exploration_rate = model.exploration_schedule(model._current_progress_remaining)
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

    def _init_callback(self) -> None:
        # a restore replays env 0's reset and the recorder's one running episode
        if self.training_env.num_envs != 1:
            raise ValueError(f"checkpoints restore one env: {self.training_env.num_envs} envs")

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        # at the first rollout start on an episode boundary once another ``every`` episodes are
        # done: with train_freq = 1 (DQN's family) or an episode (TD3's zoo setting) that is
        # the episode after each multiple of ``every``; with train_freq = n steps a rollout can
        # straddle an episode's end, and a save there could not replay the episode begun
        e, rec = self.recorder.e, self.recorder
        due = e // self.every > self._saved // self.every
        if due and rec.tally.length == 0 and e < rec.episodes:
            self.save(training_state(self.model, self.env))
            self._saved = e
