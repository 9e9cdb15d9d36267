"""The lunar lander's studies: Tables 5.7-5.8 (DQN and CT-DQN), Figure 5.9 (the lander under
the tutor alone and without control: no runs needed) and Figure 5.10 (learning curves).

Found by :mod:`ctrl_bench.studies.registry` (a ``*_studies`` module beside its scenario,
exposing ``STUDIES``).
"""

from __future__ import annotations

import numpy as np

from ctrl_bench import plots, tables
from ctrl_bench.studies.base import Figure, Select
from ctrl_bench.tables import CONTROL_DEEP, LEARNING_DEEP, TableSpec

ENV = "lunar"
DEEP = ("dqn", "ctdqn", "tutor", "random")
DEEP_ROWS = [("dqn", None), ("ctdqn", 0.01), ("ctdqn", 0.05), ("ctdqn", 0.1)]


def fig_5_9(runs, ax, velocities=((-2.0, 0.0), (-1.0, -1.0), (0.0, -2.0), (1.0, -1.0), (2.0, 0.0))):
    """The lander under the tutor alone (solid) and with no control (dotted), one colour per
    initial velocity, on one fixed ground (seed 0); ``runs`` is not used."""
    import matplotlib.pyplot as plt

    from ctrl_bench.scenarios import lunar

    fig = ax.figure
    fig.set_size_inches(11, 4)
    ax.remove()
    ax_xy, ax_v = fig.subplots(1, 2)
    from ctrl_bench import build_spec, compose

    spec = build_spec(compose(["env=lunar", "algo=tutor", "tutor=lunar"]))  # as conf/ states them
    tutor = spec.scenario.make_tutor(spec.tutor)
    env = spec.scenario.make_deep_env(spec.steps)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, v0 in enumerate(velocities):
        for policy, style in ((tutor, "-"), (lambda obs: lunar.NOOP, ":")):
            xy, speed = lunar.rollout(env, policy, seed=0, velocity=v0)
            ax_xy.plot(xy[:, 0], xy[:, 1], style, color=colors[i % len(colors)], lw=1.2)
            ax_v.plot(
                np.arange(len(speed)),
                speed,
                style,
                color=colors[i % len(colors)],
                lw=1.2,
                label=f"v0 = {v0}" if style == "-" else None,
            )
    ax_xy.plot([-0.2, 0.2], [0, 0], "k", lw=3)
    ax_xy.set_xlabel("x")
    ax_xy.set_ylabel("y")
    ax_xy.set_title("(a) trajectories: tutor alone (solid), no control (dotted)", fontsize=10)
    ax_v.set_xlabel("step")
    ax_v.set_ylabel("|v|")
    ax_v.set_title("(b) linear speed", fontsize=10)
    ax_v.legend(fontsize=8)
    for a in (ax_xy, ax_v):
        a.grid(alpha=0.3)
    fig.suptitle("Figure 5.9: the lander under the tutor alone and without control", fontsize=11)


def fig_5_10(runs, ax, band="std"):
    """Return per episode of DQN and CT-DQN (window 100)."""
    plots.per_episode(
        "5.10",
        runs,
        "return",
        "J_e (return per episode)",
        DEEP_ROWS,
        "Return per episode, lunar lander, DQN and CT-DQN",
        ax,
        env=ENV,
        band=band,
    )


T_5_7 = TableSpec("Learning metrics, lunar lander, DQN and CT-DQN", LEARNING_DEEP,
                  Select(env=ENV, algos=DEEP), "dqn")  # fmt: skip
T_5_8 = TableSpec("Control metrics, lunar lander, DQN and CT-DQN", CONTROL_DEEP,
                  Select(env=ENV, algos=DEEP), "dqn")  # fmt: skip

# Figure 5.9 needs no runs: it goes with Table 5.7 on the command line, not on a report page
FIGURES_5_7 = (
    Figure("5.9", fig_5_9, "the lander under the tutor alone and without control (no runs)",
           reads="nothing"),
    Figure("5.10", fig_5_10, "return per episode, lunar lander, DQN and CT-DQN", band=True),
)  # fmt: skip

STUDIES = (
    tables.thesis_study("5.7", T_5_7, FIGURES_5_7, order=7),
    tables.thesis_study("5.8", T_5_8, order=8),
)
