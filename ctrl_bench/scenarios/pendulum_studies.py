"""The inverted pendulum's studies: Tables 5.1-5.4 (tabular agents, rewards (3.8) and (3.9)),
Tables 5.5-5.6 (DQN and CT-DQN, reward (3.9)), Figures 5.6-5.8 (learning curves), and
Chapter 4's minimal-performance Q-learning (Section 4.3.1: its two claims, Figures 4.1, 4.2).

Found by :mod:`ctrl_bench.studies.registry` (a ``*_studies`` module beside its scenario,
exposing ``STUDIES``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench import metrics, plots, tables
from ctrl_bench.results import (
    TableError,
    algo_label,
    check_one_config,
    config_value,
    greedy_errors,
)
from ctrl_bench.studies.base import Figure, Found, Select, Study
from ctrl_bench.studies.table import StudyTable, Table
from ctrl_bench.tables import CONTROL, CONTROL_DEEP, LEARNING, LEARNING_DEEP, TableSpec

ENV = "pendulum"
PRIZE, GYM = "prize", "gym"  # the rewards (3.8) and (3.9) (env.reward)
TABULAR = ("ql", "ctql", "pctql", "tutor", "random")  # the rows of Tables 5.1 and 5.3
DEEP = ("dqn", "ctdqn", "tutor", "random")

# --- Figures 5.6-5.8: learning curves ----------------------------------------------------------

TUTORED_ROWS = [("ql", None), ("ctql", None), ("pctql", 0.01)]
DEEP_ROWS = [("dqn", None), ("ctdqn", 0.01), ("ctdqn", 0.05), ("ctdqn", 0.1)]


def fig_5_6(runs, ax, band="std"):
    """Return per episode (moving average), QL / CTQL / pCTQL (omega = 0.01), reward (3.8)."""
    plots.per_episode(
        "5.6",
        runs,
        "return",
        "J_e (return per episode)",
        TUTORED_ROWS,
        "Return per episode, reward (3.8)",
        ax,
        env=ENV,
        reward=PRIZE,
        band=band,
    )


def fig_5_7(runs, ax, band="std"):
    """Tutor share per episode (moving average), CTQL / pCTQL (omega = 0.01), reward (3.8)."""
    plots.per_episode(
        "5.7",
        runs,
        "tutor_share",
        "tutor share of steps (%)",
        TUTORED_ROWS[1:],
        "Share of steps the tutor acted, reward (3.8)",
        ax,
        env=ENV,
        reward=PRIZE,
        scale=100.0,
        band=band,
    )


def fig_5_8(runs, ax, band="std"):
    """Return per episode of DQN and CT-DQN, reward (3.9) (window 10)."""
    plots.per_episode(
        "5.8",
        runs,
        "return",
        "J_e (return per episode)",
        DEEP_ROWS,
        "Return per episode, pendulum, DQN and CT-DQN",
        ax,
        env=ENV,
        reward=GYM,
        window=10,
        band=band,
    )


FIG_5_6 = Figure("5.6", fig_5_6, "return per episode, QL, CTQL, pCTQL, reward (3.8)", band=True)
FIG_5_7 = Figure("5.7", fig_5_7, "tutor share per episode, CTQL, pCTQL, reward (3.8)", band=True)
FIG_5_8 = Figure("5.8", fig_5_8, "return per episode, pendulum, DQN and CT-DQN", band=True)

# --- Section 4.3.1: the two claims of minimal-performance Q-learning --------------------------

MPQL = Select(algos=("mpql",))


def mpql_sessions(root: Path, runs: list | None = None) -> pd.DataFrame:
    """Per mpQL session: when exploration stopped, and when the greedy rollout entered G.

    :param root: the folder searched for runs
    :param runs: the mpQL runs, already read there (None: every mpQL run under ``root``)
    """
    runs = MPQL(Found(Path(root))) if runs is None else runs
    if not runs:
        raise TableError(f"{root}: no mpql runs")
    check_one_config(algo_label("mpql"), runs)  # their sessions are pooled into one table
    rows = []
    for run in runs:
        if "explore_share" not in run.episodes:
            raise TableError(f"{run.path}: episodes have no explore_share column")
        d_bar = float(config_value(run, "algo.d_bar"))
        k_s = int(config_value(run, "algo.k_s", whole=True))
        errors = greedy_errors([run])
        for session, ep in run.episodes.sort_values("episode").groupby("session"):
            share = ep["explore_share"].to_numpy()
            exploring = np.flatnonzero(share > 0)
            err = errors[(str(run.path), session)].to_numpy()
            inside = err < d_bar
            k_enter = int(np.argmax(inside)) if inside.any() else None
            k_stay = metrics.settling_step(err, d_bar)
            rows.append(
                {
                    "run": str(run.path),
                    "session": int(session),
                    "last_exploring_episode": int(ep["episode"].iloc[exploring[-1]])
                    if exploring.size
                    else 0,
                    "explore_share_last": float(share[-1]),
                    "k_enter": k_enter,
                    "k_stay": k_stay,
                    "e_s_after": metrics.steady_state_error(err, k_stay),
                    "d_bar": d_bar,
                    "k_s": k_s,
                    "claim1": bool(share[-1] == 0.0),
                    "claim2": k_stay is not None and k_stay <= k_s,
                }
            )
    return pd.DataFrame(rows)


def mpql_table(runs, root, options) -> StudyTable:
    """The claims of Section 4.3.1, session by session, and how many sessions bear each out."""
    df = mpql_sessions(root, runs)
    na = lambda v: "N.A." if v is None or pd.isna(v) else f"{v:.0f}"  # noqa: E731
    header = ["session", "last exploring episode", "exploratory share, last episode",
              "greedy: first k in G", "greedy: in G from k", "e_s from there"]  # fmt: skip
    rows = []
    for _, r in df.iterrows():
        e_s = "N.A." if pd.isna(r["e_s_after"]) else f"{r['e_s_after']:.3f}"
        rows.append(
            [f"{r['session']}", f"{r['last_exploring_episode']}",
             f"{100 * r['explore_share_last']:.1f}%", na(r["k_enter"]), na(r["k_stay"]), e_s]
        )  # fmt: skip
    n = len(df)
    c1, c2 = int(df["claim1"].sum()), int(df["claim2"].sum())
    d_bar, k_s = df["d_bar"].iloc[0], df["k_s"].iloc[0]
    notes = (
        f"Claim 1 (exploration falls to zero in every session): {c1}/{n} sessions explore on "
        "no step of their last episode"
        + (
            f"; exploration stopped by episode {df['last_exploring_episode'].max()}." if c1 else "."
        ),
        f"Claim 2 (every trained greedy controller is within d_bar = {d_bar:g} of the goal "
        f"before k_s = {k_s}, and stays): {c2}/{n} sessions"
        + (f"; the latest enters for good at k = {df['k_stay'].max():.0f}." if c2 == n else "."),
    )
    shown = Table(header, rows, notes=notes)
    return StudyTable((shown,), Table.from_frame(df, tables.CSV_FLOAT), frame=df)


def _mpql_runs(figure, runs):
    found = plots.select(runs, [("mpql", None)], ENV)
    if not found:
        raise TableError(f"no mpql runs for Figure {figure}")
    return found[("mpql", None)]


def fig_4_1(runs, ax, band="std"):
    """mpQL's share of exploratory steps per episode, mean and band across sessions."""
    mp = _mpql_runs("4.1", runs)
    ep = pd.concat([r.episodes for r in mp], ignore_index=True)
    if "explore_share" not in ep:
        raise TableError(f"{mp[0].path}: episodes have no explore_share column")
    plots.curve(ax, plots.smoothed(ep, "explore_share", window=1, band=band), 100, "mpQL", band)
    ax.set_xlabel("episode")
    ax.set_ylabel("exploratory steps (%)")
    n = ep["session"].nunique()
    ax.set_title(
        "Figure 4.1: share of steps under the exploration policy\n"
        f"{plots.BAND_TITLES[band]} across {n} sessions",
        fontsize=10,
    )
    ax.legend()


def fig_4_2(runs, ax):
    """Distance of mpQL's greedy trajectories from the goal, mean ± 2 std across sessions."""
    mp = _mpql_runs("4.2", runs)
    wide = greedy_errors(mp)
    for col in wide.columns:
        ax.plot(wide.index, wide[col], color="0.6", lw=0.4)
    mean, std = wide.mean(axis=1), wide.std(axis=1, ddof=1).fillna(0.0)
    low, high = mean - 2 * std, mean + 2 * std
    plots.plot_band(
        ax, wide.index.to_numpy(), mean, low, high, "mean ± 2 std (grey: each controller)"
    )
    d_bar, k_s = config_value(mp[0], "algo.d_bar"), config_value(mp[0], "algo.k_s")
    ax.axhline(d_bar, color="k", ls="--", lw=1, label=f"d_bar = {d_bar}")
    ax.axvline(k_s, color="r", ls=":", lw=1, label=f"k_s = {k_s}")
    ax.set_xlabel("step k")
    ax.set_ylabel("||x_k - x*||")
    ax.set_title(
        f"Figure 4.2: distance from the goal of the {wide.shape[1]} trained greedy controllers",
        fontsize=10,
    )
    ax.legend()


# --- the declarations --------------------------------------------------------------------------


def _spec(title, columns, reward, algos, baseline):
    return TableSpec(title, columns, Select(env=ENV, reward=reward, algos=algos), baseline)


T_5_1 = _spec("Learning metrics, inverted pendulum, reward (3.8)", LEARNING, PRIZE, TABULAR, "ql")
T_5_2 = _spec("Learning metrics, inverted pendulum, reward (3.9)", LEARNING, GYM,
              ("ql", "pctql", "tutor", "random"), "ql")  # fmt: skip
T_5_3 = _spec("Control metrics, inverted pendulum, reward (3.8)", CONTROL, PRIZE, TABULAR, "ql")
T_5_4 = _spec("Control metrics, inverted pendulum, reward (3.9)", CONTROL, GYM,
              ("ql", "pctql", "tutor", "random"), "ql")  # fmt: skip
T_5_5 = _spec("Learning metrics, inverted pendulum, DQN and CT-DQN, reward (3.9)", LEARNING_DEEP,
              GYM, DEEP, "dqn")  # fmt: skip
T_5_6 = _spec("Control metrics, inverted pendulum, DQN and CT-DQN, reward (3.9)", CONTROL_DEEP,
              GYM, DEEP, "dqn")  # fmt: skip

STUDIES = (
    tables.thesis_study("5.1", T_5_1, (FIG_5_6, FIG_5_7), order=1),
    tables.thesis_study("5.2", T_5_2, order=2),
    tables.thesis_study("5.3", T_5_3, (FIG_5_6, FIG_5_7), order=3),
    tables.thesis_study("5.4", T_5_4, order=4),
    tables.thesis_study("5.5", T_5_5, (FIG_5_8,), order=5),
    tables.thesis_study("5.6", T_5_6, order=6),
    Study(
        key="mpql",
        title="Section 4.3.1: the claims of minimal-performance Q-learning (mpQL)",
        help="mpQL (Section 4.3.1): its two claims, session by session",
        select=MPQL,
        table=mpql_table,
        figures=(
            Figure("4.1", fig_4_1, "mpQL: share of exploratory steps per episode", band=True),
            Figure("4.2", fig_4_2, "mpQL: distance of the greedy controllers from the goal"),
        ),
        order=20,
    ),
)
