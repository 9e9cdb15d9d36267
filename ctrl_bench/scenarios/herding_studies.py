"""The herding study (Section 5.4.1): the thesis's four claims against our runs (the tutor
alone, QL, CTQL) and Figures 5.2-5.5 (the radial coordinates of herder and target against
time).

Found by :mod:`ctrl_bench.studies.registry` (a ``*_studies`` module beside its scenario,
exposing ``STUDIES``).
"""

from __future__ import annotations

import pandas as pd

from ctrl_bench.results import Run, TableError, config_value, read_trajectories
from ctrl_bench.studies.base import Figure, Select, Study
from ctrl_bench.studies.table import StudyTable, Table

ENV = "herding"
ALGOS = ("tutor", "ql", "ctql")  # the runs the claims read

# --- the four claims ---------------------------------------------------------------------------


def _runs_of(runs: list[Run], algo: str) -> list[Run]:
    mine = [r for r in runs if r.config["algo"]["name"] == algo]
    for r in mine:  # the claims name each run's E
        config_value(r, "episodes", whole=True)
    return mine


def _reached(run: Run) -> tuple[int, int, list[float]]:
    """Sessions whose greedy rollout brought the target into G and kept it, and their times."""
    dt = float(config_value(run, "env.dt"))
    k_s = run.control["k_s"]
    times = [float(k) * dt for k in k_s if pd.notna(k)]
    return len(times), len(k_s), times


def herding_table(runs, root, options) -> StudyTable:
    """The thesis's four herding claims against our runs (one run per algo under ``root``; a
    missing one says so in its line)."""
    rows = []

    def fmt_times(ts):
        return ", ".join(f"{t:.1f}" for t in ts) if ts else "-"

    for algo, claim in (
        ("tutor", "the tutor alone fails to bring the target into the goal region"),
        ("ql", "QL's greedy policy still fails after training"),
    ):
        mine = _runs_of(runs, algo)
        if not mine:
            rows.append((claim, "no run", ""))
            continue
        run = min(mine, key=lambda r: r.config["episodes"])
        n, s, ts = _reached(run)
        rows.append(
            (
                claim,
                f"{n}/{s} sessions reach the goal (E = {run.config['episodes']})",
                f"settling time (s): {fmt_times(ts)}",
            )
        )
    mine = _runs_of(runs, "ctql")
    if mine:
        run = min(mine, key=lambda r: r.config["episodes"])
        ep = run.episodes[run.episodes["episode"] == 1]
        first = ep["settling_time"].dropna().tolist() if "settling_time" in ep else []
        rows.append(
            (
                "CTQL succeeds from its first episode",
                f"{int(ep['goal'].sum())}/{len(ep)} sessions reach the goal in episode 1",
                f"settling time (s): {fmt_times(first)}",
            )
        )
        n, s, ts = _reached(run)
        rows.append(
            (
                f"after {run.config['episodes']} episodes CTQL needs < 10 s (thesis: vs "
                "about 68 s in its first episode)",
                f"{n}/{s} greedy rollouts reach the goal; "
                f"{sum(t < 10 for t in ts)}/{s} in under 10 s",
                f"settling time (s): {fmt_times(ts)}",
            )
        )
    else:
        rows.append(("CTQL", "no run", ""))
    shown = Table(("thesis's claim", "what we measured", "detail"), rows)
    frame = pd.DataFrame(rows, columns=["claim", "ours", "detail"])
    return StudyTable((shown,), Table.from_frame(frame), frame=frame)


# --- Figures 5.2-5.5 ---------------------------------------------------------------------------


def _csv(run, name):
    return read_trajectories(run, name, ["x1", "x2"])


def _herding_figure(figure, runs, ax, algo, file, what):
    mine = [
        r for r in runs if r.config["env"].get("name") == ENV and r.config["algo"]["name"] == algo
    ]
    if not mine:
        raise TableError(f"no herding runs of algo={algo} for Figure {figure}")
    for r in mine:
        config_value(r, "episodes", whole=True)
    run = min(mine, key=lambda r: (r.config["episodes"], str(r.path)))
    traj = _csv(run, file)
    traj = traj[traj["session"] == traj["session"].min()].dropna()
    dt = float(config_value(run, "env.dt"))
    rho_g = config_value(run, "env.rho_g")
    t = traj["k"].to_numpy() * dt
    ax.plot(t, traj["x1"], "k", lw=1.3, label="herder |x_h|")
    ax.plot(t, traj["x2"], "r", lw=1.3, label="target |x_t|")
    ax.axhline(rho_g, color="g", lw=1.2, label="goal radius rho_g")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("radial coordinate (m)")
    e = run.config["episodes"]
    ax.set_title(f"Figure {figure}: {what.format(E=e)} (session 0)", fontsize=10)
    ax.legend()


def fig_5_2(runs, ax):
    """The tutor alone."""
    _herding_figure("5.2", runs, ax, "tutor", "greedy.csv", "the tutor alone")


def fig_5_3(runs, ax):
    """QL's greedy policy after training."""
    _herding_figure("5.3", runs, ax, "ql", "greedy.csv", "QL's greedy policy after {E} episodes")


def fig_5_4(runs, ax):
    """CTQL's first episode."""
    _herding_figure("5.4", runs, ax, "ctql", "first_episode.csv", "CTQL in its first episode")


def fig_5_5(runs, ax):
    """CTQL's greedy policy after training."""
    _herding_figure(
        "5.5", runs, ax, "ctql", "greedy.csv", "CTQL's greedy policy after {E} episodes"
    )


STUDIES = (
    Study(
        key="herding",
        title="Section 5.4.1: the claims of the herding study",
        help="herding (Section 5.4.1): the thesis's four claims against the runs",
        select=Select(env=ENV, algos=ALGOS),
        table=herding_table,
        figures=(
            Figure("5.2", fig_5_2, "herding: the tutor alone, radial coordinates against time"),
            Figure("5.3", fig_5_3, "herding: QL's greedy policy after training"),
            Figure("5.4", fig_5_4, "herding: CTQL in its first episode"),
            Figure("5.5", fig_5_5, "herding: CTQL's greedy policy after training"),
        ),
        order=21,
    ),
)
