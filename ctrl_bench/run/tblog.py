"""TensorBoard logs of a run (``log=tensorboard``): under ``RUN/tensorboard/session_NNNN/``,
the session's records per episode (return, length, goal, the tutor's, random and exploring
shares), its learning metrics (J_avg, E_t, J_avg_t) and control metrics (k_s, e_s, J_greedy),
written as the session is saved; and, for stable-baselines3's classes (``engine=gym``), the
library's own logger (``train/loss``, ``rollout/exploration_rate``, ``time/fps``, ...) in
``session_NNNN/trainer`` as it trains. Nothing of it goes into the records.

    ctrl-bench run env=lunar algo=ctdqn log=tensorboard out=runs/lander
    tensorboard --logdir runs/lander/tensorboard

It needs the ``tensorboard`` package: ``pip install 'ctrl-bench[tb]'``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ctrl_bench import metrics
from ctrl_bench.run import records

TB_DIR = "tensorboard"  # in the run folder
LOGS = (None, "tensorboard")  # the values of the config key ``log``


def missing() -> str | None:
    """Why TensorBoard logs cannot be written here (None: they can)."""
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError:
        return "needs the tensorboard package: pip install 'ctrl-bench[tb]'"
    return None


def session_dir(log_dir: Path | str, session: int) -> Path:
    """Session ``session``'s log folder under the run's ``tensorboard/``."""
    return Path(log_dir) / f"session_{session:04d}"


def trainer_logger(log_dir: Path | str, session: int):
    """stable-baselines3's logger writing TensorBoard events in the session's ``trainer/``."""
    from stable_baselines3.common.logger import configure

    return configure(str(session_dir(log_dir, session) / "trainer"), ["tensorboard"])


def write_session(log_dir: Path | str, raw: dict) -> Path:
    """A finished session's records as TensorBoard scalars (one step per episode; the
    session's metrics at its last episode); its folder."""
    from torch.utils.tensorboard import SummaryWriter

    session = int(raw["session"])
    frame = records.episodes_frame(session, raw["out"])
    folder = session_dir(log_dir, session)
    with SummaryWriter(log_dir=str(folder / "episodes")) as w:
        for name in ("return", "length", "goal", "tutor_share", "random_share", "explore_share"):
            for episode, v in zip(frame["episode"], frame[name], strict=True):
                w.add_scalar(f"episode/{name}", float(v), int(episode))
        last = len(frame)
        learned = metrics.learning_metrics(frame["return"].to_numpy(), frame["goal"].to_numpy())
        control = dict(zip(records.CONTROL_COLUMNS[1:], np.asarray(raw["control"]), strict=True))
        for group, values in (("learning", learned), ("control", control)):
            for name, v in values.items():
                if v is not None and np.isfinite(float(v)):
                    w.add_scalar(f"{group}/{name}", float(v), last)
    return folder
