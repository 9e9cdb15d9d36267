"""The session protocol both deep engines follow, stated once.

The reference engine (stable-baselines3, :mod:`ctrl_bench.run.engines.sb3`) and the fast one
(:mod:`ctrl_bench.run.engines.lockstep`) train a session the same way; this module is what they
share, so that the two cannot drift apart:

- the seed split: a session's seed sequence gives its model seed and its evaluation seed;
- who acts at a training step: warm-up, the tutor's coin (eq. 5.10 with epsilon^c = 0), then
  epsilon's coin (DQN's family) or the algorithm's own exploration;
- an episode's record (:class:`EpisodeTally`: return, length, goal, steps per source) and the
  NaN checks at its end, with their messages;
- the greedy snapshot's fallback (a run shorter than the snapshot episode takes the final
  policy) and the checkpoint payload around an engine's own training state.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ctrl_bench.agents.tabular import SRC_GREEDY, SRC_RANDOM, SRC_TUTOR
from ctrl_bench.run import records

WARMUP = -1  # who_acts: a warm-up step (stable-baselines3's uniform random actions)


def split_seed(seq: np.random.SeedSequence) -> tuple[int, int]:
    """(model seed, evaluation seed) of a session: the model seed seeds the network, the
    session's generator (or stable-baselines3's) and the first reset; the evaluation seed the
    greedy rollout's reset."""
    model_seed, eval_seed = (int(v) for v in seq.generate_state(2) % (2**31))
    return model_seed, eval_seed


def who_acts(
    coin: Callable[[], float],
    t: int,
    learning_starts: int,
    omega: float,
    epsilon: float | None,
    tutor: Callable[[], bool] | None = None,
) -> int:
    """Who picks the action of training step ``t``: :data:`WARMUP`, ``SRC_TUTOR``,
    ``SRC_RANDOM`` (epsilon's random action) or ``SRC_GREEDY`` (the agent: its greedy action,
    or with ``epsilon=None`` its own exploration, SAC's sampling or TD3's noise).

    The coins come from ``coin`` in a fixed order, each only when it is needed: the tutor's
    when ``omega > 0``, then epsilon's, so that omega = 0 draws what the untutored algorithm
    draws. ``tutor``: another way of using the tutor (:mod:`ctrl_bench.agents.tutor_use`),
    whose decision stands for omega's coin.
    """
    if t < learning_starts:
        return WARMUP
    if tutor is not None:
        if tutor():
            return SRC_TUTOR
    elif omega > 0.0 and coin() < omega:  # eq. (5.10), epsilon^c = 0
        return SRC_TUTOR
    if epsilon is not None and coin() < epsilon:
        return SRC_RANDOM
    return SRC_GREEDY


class EpisodeTally:
    """A session's per-episode records as it trains: the running episode's return, length and
    steps per source, closed into its row of ``out`` (:data:`ctrl_bench.run.records.OUT`).

    :param episodes: E, the rows of ``out``
    """

    def __init__(self, episodes: int):
        self.out = records.empty(episodes)
        self.e = 0  # episodes closed
        self.ret = 0.0
        self.length = 0
        self.counts = np.zeros(records.N_OUT - records.SOURCES)

    def step(self, reward: float, source: int) -> None:
        self.ret += float(reward)
        self.length += 1
        self.counts[source] += 1

    def close(self, goal: bool) -> None:
        """End the running episode: its row of ``out``, and a fresh tally."""
        row = self.out[self.e]
        row[records.RETURN], row[records.LENGTH] = self.ret, self.length
        row[records.GOAL] = float(goal)
        row[records.SOURCES : records.N_OUT] = self.counts
        self.e += 1
        self.ret, self.length = 0.0, 0
        self.counts[:] = 0

    def fault(self, session: int, weights_finite: Callable[[], bool]) -> str | None:
        """The NaN check after an episode closed: what went wrong, or None. The weights are
        checked only when the return is finite."""
        if not np.isfinite(self.out[self.e - 1, records.RETURN]):
            return f"session {session}, episode {self.e}: a NaN or infinite return"
        if not weights_finite():
            return (
                f"session {session}, episode {self.e}: a NaN or infinite network weight (the "
                "loss diverged); the session stops"
            )
        return None

    def restore(self, out: np.ndarray, e: int) -> None:
        self.out[:] = out
        self.e = int(e)


def snapshot_or_final(snapshot: dict | None, evaluate: Callable[[], tuple]) -> dict:
    """The greedy snapshot taken at the snapshot episode, or, when the run had fewer episodes,
    the final policy's: {"control": ..., "traj": ...}."""
    if snapshot:
        return snapshot
    control, traj = evaluate()
    return {"control": control, "traj": traj}


def checkpoint_payload(
    training: dict, tally: EpisodeTally, snapshot: dict | None, fingerprint: str | None
) -> dict:
    """What a session checkpoint holds around the engine's own ``training`` state: the records
    so far, the episode count, the greedy snapshot if taken, the records' shape (a resume of
    another shape starts over) and the fingerprint of what produced the session."""
    return {
        "training": training,
        "out": tally.out.copy(),
        "e": tally.e,
        "snapshot": dict(snapshot or {}),
        "shape": tally.out.shape,
        "fingerprint": fingerprint,
    }
