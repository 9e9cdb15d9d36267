"""The records a session produces: the layout of its raw per-episode array and the columns of
the results files, in one place.

A session's training loop (compiled or not) fills one row per episode of a float array with
the columns of :data:`OUT`: the return, the length, the goal condition, then how many steps
each action source chose (the codes of :mod:`ctrl_bench.agents.tabular`), then any extra
columns its scenario adds (herding: the settling time). :func:`episodes_frame` turns it into the
tidy rows of ``episodes.csv``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ctrl_bench.agents import tabular as tab
from ctrl_bench.checks import NumericalFault

# --- the raw per-episode array -----------------------------------------------------------------
RETURN, LENGTH, GOAL = 0, 1, 2
SOURCES = 3  # SOURCES + tab.SRC_*: steps chosen by that source
N_OUT = SOURCES + tab.N_SOURCES  # the columns every scenario fills; extras come after
OUT = ("return", "length", "goal", "n_greedy", "n_random", "n_tutor", "n_tutor_random",
       "n_exploit")  # fmt: skip
assert len(OUT) == N_OUT

# --- the results files ---------------------------------------------------------------------------
EPISODE_COLUMNS = [
    "session",
    "episode",
    "return",
    "length",
    "goal",
    "tutor_share",
    "random_share",
    "explore_share",
]
CONTROL_COLUMNS = ["session", "k_s", "e_s", "J_greedy"]
# the final policy's rollout: x1, x2 and the error whose norm the control metrics read
# ((theta, theta_dot) on the pendulum, (x, y) on the lander)
GREEDY_COLUMNS = ["session", "k", "x1", "x2", "error"]
# car racing: the greedy policy's return on each fixed evaluation track
TRACK_COLUMNS = ["session", "track", "seed", "return", "length"]


def empty(episodes: int, extra: int = 0) -> np.ndarray:
    """A session's raw per-episode array, all zeros."""
    return np.zeros((episodes, N_OUT + extra))


def episodes_frame(session: int, out: np.ndarray, extra: tuple[str, ...] = ()) -> pd.DataFrame:
    """The tidy ``episodes.csv`` rows of one session from its raw array ``out``.

    :param extra: names of the columns after the first :data:`N_OUT` (a scenario's own)
    """
    n = int(out.shape[0])
    counts = out[:, SOURCES:N_OUT] / out[:, LENGTH : LENGTH + 1]
    frame = pd.DataFrame(
        {
            "session": session,
            "episode": np.arange(1, n + 1),
            "return": out[:, RETURN],
            "length": out[:, LENGTH].astype(np.int64),
            "goal": out[:, GOAL].astype(np.int64),
            "tutor_share": counts[:, tab.SRC_TUTOR],
            "random_share": counts[:, tab.SRC_RANDOM] + counts[:, tab.SRC_TUTOR_RANDOM],
            "explore_share": counts[:, tab.SRC_RANDOM] + counts[:, tab.SRC_GREEDY],
        }
    )
    for i, name in enumerate(extra):
        frame[name] = out[:, N_OUT + i]
    return frame


def trajectory_frame(session: int, traj: np.ndarray) -> pd.DataFrame:
    """``greedy.csv`` (or ``first_episode.csv``) rows from an (N + 1, 3) rollout array."""
    return pd.DataFrame(
        {
            "session": session,
            "k": np.arange(traj.shape[0]),
            "x1": traj[:, 0],
            "x2": traj[:, 1],
            "error": traj[:, 2],
        }
    )


def raw(session: int, out: np.ndarray, traj: np.ndarray, control: dict, first=None) -> dict:
    """A session's raw results: the per-episode array (:data:`ctrl_bench.run.records.OUT`), the
    greedy record, the control metrics and, when kept, the first training episode."""
    keys = CONTROL_COLUMNS[1:]
    ctrl = np.array([np.nan if control.get(k) is None else control[k] for k in keys])
    result = {"session": session, "out": out, "traj": traj, "control": ctrl}
    if first is not None:
        result["first"] = first
    return result


def check_finite(bad: int, session: int, start: int, out: np.ndarray) -> None:
    """Raise :class:`NumericalFault` when a chunk of episodes stopped on a non-finite value
    (``bad``: the index in the chunk, or -1)."""
    if bad >= 0:
        what = "Q-value" if np.isfinite(out[start + bad, RETURN]) else "return"
        raise NumericalFault(
            f"session {session}, episode {start + bad + 1}: a NaN or infinite {what}; "
            "the session stops"
        )
