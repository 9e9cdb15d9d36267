"""Car racing's studies: Tables 5.9-5.10 (DQN and CT-DQN from pixels; the greedy returns also
per evaluation track) and Figure 5.12 (learning curves).

Found by :mod:`ctrl_bench.studies.registry` (a ``*_studies`` module beside its scenario,
exposing ``STUDIES``).
"""

from __future__ import annotations

from ctrl_bench import plots, tables
from ctrl_bench.studies.base import Figure, Select
from ctrl_bench.tables import TableSpec

ENV = "carracing"
DEEP = ("dqn", "ctdqn", "tutor", "random")
# car racing has no goal condition (3.3.3): E_t, J_avg,t, k_s and e_s do not exist
LEARNING_CAR = (("J_avg", "J_avg", 1),)
# J^pi_g: each session's mean over the evaluation tracks, then across sessions; per track:
# every (session, track) return pooled, the spread a reader of Table 5.10 sees
CONTROL_CAR = (("J_greedy", "J^pi_g", 1), ("J_greedy_tracks", "J^pi_g per track", 1))


def fig_5_12(runs, ax, band="std"):
    """Return per episode of DQN and CT-DQN (omega = 0.05) (window 50)."""
    plots.per_episode(
        "5.12",
        runs,
        "return",
        "J_e (return per episode)",
        [("dqn", None), ("ctdqn", 0.05)],
        "Return per episode, car racing, DQN and CT-DQN",
        ax,
        env=ENV,
        window=50,
        band=band,
    )


T_5_9 = TableSpec("Learning metrics, car racing, DQN and CT-DQN", LEARNING_CAR,
                  Select(env=ENV, algos=DEEP), "dqn")  # fmt: skip
T_5_10 = TableSpec("Control metrics, car racing, DQN and CT-DQN", CONTROL_CAR,
                   Select(env=ENV, algos=DEEP), "dqn")  # fmt: skip

FIG_5_12 = Figure("5.12", fig_5_12, "return per episode, car racing, DQN and CT-DQN", band=True)

STUDIES = (
    tables.thesis_study("5.9", T_5_9, (FIG_5_12,), order=9),
    tables.thesis_study("5.10", T_5_10, order=10),
)
