"""The study of any env (``ctrl-bench table study``, ``plot study``): one row per algorithm and
omega, learning and control metrics, Welch's test and the interval estimates against a
baseline row, and the return per episode of every row; on a report page, one such study per
env of the runs no other study reads.

Found by :mod:`ctrl_bench.studies.registry` (a ``*_studies`` module of
:mod:`ctrl_bench.studies`, exposing ``STUDIES``).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ctrl_bench import plots, tables
from ctrl_bench.agents import catalog
from ctrl_bench.results import Run, TableError, find_runs, row_key, row_label, row_order
from ctrl_bench.studies.base import Figure, Options, Study
from ctrl_bench.studies.table import StudyTable, Table

# the baseline row where --baseline does not name one: DQN's where there is one (the thesis's
# deep tables test against it), else the first row; named by its declaration
DEFAULT_BASELINE = catalog.DQN.name

# (column, header, decimals, kind)
STUDY_METRICS = [
    ("J_avg", "J_avg", 1, "learning"),
    ("E_t", "E_t", 0, "learning"),
    ("J_avg_t", "J_avg,t", 1, "learning"),
    ("J_greedy", "J^pi_g", 1, "control"),
    ("k_s", "k_s", 0, "control"),
    ("e_s", "e_s", 2, "control"),
]


def _env_of(run: Run) -> tuple[str, str | None]:
    env = run.config["env"]
    return env["name"], env.get("id")


def _env_text(env: tuple[str, str | None]) -> str:
    return f"env.name={env[0]}" + (f", env.id={env[1]}" if env[1] is not None else "")


def build_study(
    root: Path, baseline: str | None = None, runs: list[Run] | None = None
) -> pd.DataFrame:
    """A tidy study table of the runs under ``root`` (or of ``runs``, found there), all of one
    env (``env.name``, and ``env.id`` where set): one line per (row, metric) with mean, std, n,
    p-value of Welch's test against the baseline row and the interval estimates of
    :func:`ctrl_bench.tables.intervals`. ``baseline``: the algo of that row (its first row
    where it has several omegas); by default :data:`DEFAULT_BASELINE` where there is one, else
    the first row. A metric no session has (k_s and e_s on an env with no error signal) is
    left out."""
    root = Path(root)
    runs = find_runs(root) if runs is None else runs
    if not runs:
        raise TableError(f"{root}: no runs")
    env = _env_of(runs[0])
    for run in runs[1:]:
        if _env_of(run) != env:
            raise TableError(
                f"{root}: runs of two envs, {runs[0].path}/ ({_env_text(env)}) and {run.path}/ "
                f"({_env_text(_env_of(run))}): a study table is of one env (put the others "
                "under another --runs)"
            )
    groups = tables.by_row(runs)
    if baseline is None:
        preferred = DEFAULT_BASELINE
        baseline = preferred if any(a == preferred for a, _ in groups) else next(iter(groups))[0]
    base_key = next((k for k in groups if k[0] == baseline), None)
    if base_key is None:
        algos = ", ".join(dict.fromkeys(algo for algo, _ in groups))
        raise TableError(f"{root}: no {baseline} runs for the baseline row (algos: {algos})")
    order = [base_key, *(k for k in groups if k != base_key)]
    lines = []
    for key in order:
        df = groups[key]
        for col, _header, _dec, kind in STUDY_METRICS:
            ref = groups[base_key] if key != base_key else None
            lines.append(
                {
                    "env": env[1] if env[1] is not None else env[0],
                    "row": row_label(key),
                    "algorithm": key[0],
                    "omega": key[1],
                    "baseline": key == base_key,
                    "kind": kind,
                    **tables.metric_cells(col, df, ref),
                }
            )
    tidy = pd.DataFrame(lines)
    present = tidy.groupby("metric", sort=False)["n"].transform("max") > 0
    return tidy[present].reset_index(drop=True)


def study_table(runs: list[Run], root: Path, options: Options) -> StudyTable:
    """:func:`build_study` of ``runs`` (found under ``root``) against ``options.baseline``: the
    rows' mean ± std, bold where Welch's test against the baseline gives p < 0.05, and with
    ``options.stats == "full"`` the table of interval estimates; the title names the env."""
    tidy = build_study(Path(root), options.baseline, runs)
    shown = set(tidy["metric"])
    columns = [(col, head, dec) for col, head, dec, _kind in STUDY_METRICS if col in shown]
    header, rows, n_sessions = tables.grid(tidy, columns)
    env = tidy["env"].iloc[0]
    base = tidy.loc[tidy["baseline"], "row"].iloc[0]
    title = f"Study: {env}, learning and control metrics against {base}"
    caption = (
        f"{env}: mean ± std across sessions (S = {n_sessions}); first row: the baseline; bold: "
        f"Welch's t-test against {base} gives p < {tables.ALPHA}; (n/S): sessions where the "
        "metric exists."
    )
    out = [Table(header, rows, caption)]
    if options.stats == "full":
        header, rows = tables.stats_rows(tidy, columns)
        out.append(Table(header, rows, tables.stats_caption(base, tidy, columns, False)))
    return StudyTable(tuple(out), Table.from_frame(tidy, tables.CSV_FLOAT), title, frame=tidy)


def render_study(
    root: Path,
    fmt: str = "md",
    baseline: str | None = None,
    stats_shown: str = "full",
    runs: list[Run] | None = None,
) -> str:
    """:func:`build_study` as Markdown (``md``), LaTeX (``tex``) or the tidy CSV (``csv``);
    ``stats_shown`` as in :func:`ctrl_bench.tables.render`; ``runs``: as in
    :func:`build_study`."""
    if stats_shown not in tables.STATS:
        raise TableError(f"stats={stats_shown!r}: choose one of {', '.join(tables.STATS)}")
    root = Path(root)
    runs = find_runs(root) if runs is None else runs
    return study_table(runs, root, Options(stats=stats_shown, baseline=baseline)).render(fmt)


# --- the return per episode of every row --------------------------------------------------


def study_axes(runs, rows: list[str], title: str, ax, band: str = "std") -> None:
    """Return per episode of each row (labels ``rows``, in that order) of a study of any env:
    per session a trailing moving average over max(1, E // 20) episodes (none where that is
    1), then mean and the band across sessions (the sessions of pooled runs kept apart)."""
    groups: dict = {}
    for run in runs:
        groups.setdefault(row_label(row_key(run.config)), []).append(run)
    n_episodes = max(int(r.episodes["episode"].max()) for r in runs)
    window = max(1, n_episodes // 20)
    for label in rows:
        frames = []
        for i, run in enumerate(groups.get(label, [])):
            ep = run.episodes[["session", "episode", "return"]].copy()
            ep["session"] = [f"{i}/{int(s)}" for s in ep["session"]]
            frames.append(ep)
        if frames:
            plots.curve(ax, plots.smoothed(pd.concat(frames, ignore_index=True), "return",
                                       window, band), 1.0, label, band)  # fmt: skip
    ax.set_xlabel("episode")
    ax.set_ylabel("J_e (return per episode)")
    smoothing = plots.smoothing_text(window) + " (trailing)" * (window > 1)
    ax.set_title(
        f"{title}: return per episode\n{smoothing}, {plots.BAND_TITLES[band]} across sessions",
        fontsize=10,
    )
    ax.legend(fontsize=8)


def fig_study(runs, ax, band="std"):
    """``ctrl-bench plot study``: :func:`study_axes` of every row under --runs, one env."""
    if not runs:
        raise TableError("no runs")
    envs = {(r.config["env"]["name"], r.config["env"].get("id")) for r in runs}
    if len(envs) > 1:
        raise TableError(f"runs of {len(envs)} envs: a study figure is of one env")
    name, env_id = envs.pop()
    keys = sorted({row_key(r.config) for r in runs}, key=row_order)
    study_axes(runs, [row_label(k) for k in keys], env_id or name, ax, band)


STUDIES = (
    Study(
        key="study",
        title="Study",  # on the report page: "Study: ENV" until its table names its baseline
        help="learning and control metrics of every row under --runs against --baseline "
        "(any env, one at a time)",
        select=lambda found: found.runs,
        table=study_table,
        figures=(
            Figure(
                "study",
                fig_study,
                "return per episode of every row under --runs (any env)",
                band=True,
                caption="Return per episode",
            ),
        ),  # fmt: skip
        order=1000,
        leftover=True,
    ),
)
