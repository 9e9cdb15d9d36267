"""The shared machinery of the tables: metrics per session and per row, Welch's test and the
interval estimates against a baseline row, the cells and captions of the thesis's tables, and
the thesis tables as studies (:func:`thesis_study`); :func:`render` and :func:`build` give any
declared study's table by its key (:mod:`ctrl_bench.studies.registry`).

Everything is computed from the results files of each run (``config.yaml``, ``episodes.csv``
or ``episodes.csv.gz``, ``control.csv``), so a table can always be rebuilt without training.
Reading and checking them is :mod:`ctrl_bench.results`'s work. Which runs a table reads, its
rows and its baseline are its study's declaration (``ctrl_bench/scenarios/*_studies.py``):
nothing here names a scenario or an algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench import metrics, stats
from ctrl_bench.results import (
    Run,
    TableError,
    algo_label,
    check_one_config,
    row_key,
    row_label,
    row_order,
)
from ctrl_bench.studies import registry
from ctrl_bench.studies.base import Figure, Found, Options, Select, Study
from ctrl_bench.studies.table import Cell, StudyTable, Table

ALPHA = 0.05  # significance level of the bold marks
LOWER_IS_BETTER = ("E_t", "k_s", "e_s", "e_s_over_xmax")  # P(better) reads these downwards
# times to an event that may never come: censored at the budget (E episodes, N steps)
CENSORED_AT = {"E_t": "episodes", "k_s": "steps"}
STATS = ("welch", "full")  # how much a Markdown table shows; the CSV always holds everything
CSV_FLOAT = "%.6g"  # the tidy CSV's numbers

# the columns of a table, (column, header, decimals): the learning and control metrics of the
# tabular and of the deep agents
LEARNING = (("E_t", "E_t", 0), ("J_avg", "J_avg", 0), ("J_avg_t", "J_avg,t", 0))
CONTROL = (("k_s", "k_s", 0), ("e_s_over_xmax", "e_s/x_max (%)", 1), ("J_greedy", "J^pi_g", 0))
LEARNING_DEEP = (("E_t", "E_t", 0), ("J_avg", "J_avg", 1), ("J_avg_t", "J_avg,t", 1))
CONTROL_DEEP = (("k_s", "k_s", 0), ("e_s", "e_s", 2), ("J_greedy", "J^pi_g", 1))
POOLED = ("J_greedy_tracks",)  # metrics whose cells hold several values per session
# the scale of the thesis's own runs, (S, E), of the tables whose values --paper sets beside
# ours (conf/experiment/table5_*.yaml run them so): a table of other runs says so
THESIS_SCALE = {
    **dict.fromkeys(("5.1", "5.2", "5.3", "5.4"), (10, 10_000)),
    **dict.fromkeys(("5.5", "5.6"), (3, 100)),
    **dict.fromkeys(("5.7", "5.8"), (3, 1000)),
}


@dataclass(frozen=True)
class TableSpec:
    """A table of the thesis: one row per algorithm and omega, Welch's test against a baseline.

    :param title: its title (after "Table N:")
    :param columns: its metrics, each (column of the tidy data, header, decimals)
    :param select: the runs it reads
    :param baseline: the algo of the row the others are tested against
    """

    title: str
    columns: tuple[tuple[str, str, int], ...]
    select: Select
    baseline: str


# --- metrics per session and per row ------------------------------------------------------


def session_metrics(run: Run) -> pd.DataFrame:
    """Learning and control metrics of every session of one run."""
    x_max = float(run.config["env"].get("x_max", 1.0))
    rows = []
    ctrl = run.control.set_index("session")
    for session, ep in run.episodes.sort_values(["session", "episode"]).groupby("session"):
        row = {"session": int(session), **metrics.learning_metrics(ep["return"], ep["goal"])}
        if session in ctrl.index:
            c = ctrl.loc[session]
            e_s = c["e_s"]
            row.update(
                k_s=c["k_s"],
                e_s=e_s,
                e_s_over_xmax=100.0 * e_s / x_max if pd.notna(e_s) else None,
                J_greedy=c["J_greedy"],
            )
        if run.tracks is not None:
            row["J_greedy_tracks"] = run.tracks.loc[run.tracks["session"] == session, "return"]
            row["J_greedy_tracks"] = row["J_greedy_tracks"].to_numpy(dtype=float)
        rows.append(row)
    return pd.DataFrame(rows)


def by_row(runs: list[Run]) -> dict:
    """Per-row session metrics of ``runs``, keyed by row (:func:`row_key`), in row order; the
    runs of a row are pooled (one config, distinct sessions, one scale)."""
    groups: dict = {}
    for run in runs:
        groups.setdefault(row_key(run.config), []).append(run)
    out = {}
    for k, rs in sorted(groups.items(), key=lambda kv: row_order(kv[0])):
        check_one_config(row_label(k), rs)
        frames = []
        for run in rs:
            df = session_metrics(run)
            df["run"] = str(run.path)
            df["seed"] = run.config.get("seed")
            df["episodes"] = run.config.get("episodes")
            df["steps"] = run.config.get("steps")
            frames.append(df)
        df = pd.concat(frames, ignore_index=True)
        _check_pool(row_label(k), df)
        out[k] = df
    return out


def _check_pool(label: str, df: pd.DataFrame) -> None:
    """Sessions pooled into one row must be distinct and of one scale."""
    dup = df[df.duplicated(["seed", "session"], keep=False)]
    if len(dup):
        first = dup.iloc[0]
        runs = sorted(dup[dup["session"] == first["session"]]["run"])
        raise TableError(
            f"row {label}: session {first['session']} (seed {first['seed']}) appears twice, in "
            f"{runs[0]} and {runs[1]}"
        )
    if df[["episodes", "steps"]].drop_duplicates().shape[0] > 1:
        runs = df.drop_duplicates(["episodes", "steps"])["run"].tolist()
        raise TableError(f"row {label}: runs of different E or N pooled: {runs[0]} and {runs[1]}")


# --- the table ---------------------------------------------------------------------------------


def paper_values() -> pd.DataFrame:
    """The thesis's printed values of Tables 5.1-5.10 and 6.2 (our transcription)."""
    with resources.files("ctrl_bench").joinpath("data/thesis_tables.csv").open() as f:
        return pd.read_csv(f, dtype={"table": str})


def build_spec(table: str, spec: TableSpec, runs: list[Run], root: Path) -> pd.DataFrame:
    """A thesis table tidy: one line per (row, metric) with mean, std, n, p-value and thesis
    values, from the ``runs`` its ``spec`` selected under ``root``."""
    groups = by_row(runs)
    if not groups:
        raise TableError(f"{root}: no runs for Table {table} ({spec.select.describe()})")
    base = groups.get((spec.baseline, None))
    paper = paper_values()
    paper = paper[paper["table"] == table]
    lines = []
    for key, df in groups.items():
        algo, omega = key
        for col, _header, _dec in spec.columns:
            compared = base is not None and key != (spec.baseline, None) and col in base
            pap = paper[(paper["algorithm"] == algo_label(algo)) & (paper["metric"] == col)]
            if omega is None:
                pap = pap[pap["omega"].isna()]
            else:
                pap = pap[np.isclose(pap["omega"].fillna(-1), omega)]
            lines.append(
                {
                    "row": row_label(key),
                    "algorithm": algo,
                    "omega": omega,
                    **metric_cells(col, df, base if compared else None),
                    "thesis_printed": bool(len(pap)),
                    "thesis_mean": pap["mean"].iloc[0] if len(pap) else None,
                    "thesis_std": pap["std"].iloc[0] if len(pap) else None,
                    "thesis_bold": bool(pap["bold"].iloc[0]) if len(pap) else False,
                }
            )
    return thesis_power(pd.DataFrame(lines), (spec.baseline, None))


def metric_cells(col: str, df: pd.DataFrame, base: pd.DataFrame | None) -> dict:
    """A row's cells of metric ``col`` in a tidy table, in their column order: the metric, its
    sessions with a value and in all, mean, std, Welch's p against the baseline's sessions
    ``base`` (None: the baseline row, or none) and whether p < ALPHA, then :func:`intervals`."""
    values = values_of(df, col)
    mean, std, n = stats.mean_std(values)
    p = stats.welch_p(values, values_of(base, col)) if base is not None else None
    return {"metric": col, "n": n, "sessions": len(df), "mean": mean, "std": std, "p_value": p,
            "significant": p is not None and p < ALPHA, **intervals(col, df, base)}  # fmt: skip


def intervals(col: str, df: pd.DataFrame, base: pd.DataFrame | None) -> dict:
    """A cell's interval estimates (:mod:`ctrl_bench.stats`): against the baseline's sessions
    ``base`` (None for the baseline row itself, or where there is none) the difference of means
    with its bootstrap and Welch 95% intervals, P(better) with its interval and the smallest
    difference Welch's test detects at 80% power; for every row the interquartile mean (S >= 4)
    and, for E_t and k_s, the Kaplan-Meier median with sessions censored at the budget and the
    log-rank p against the baseline."""
    values = values_of(df, col)
    lower = col in LOWER_IS_BETTER
    out = dict.fromkeys(INTERVAL_COLUMNS)
    out["better"] = "lower" if lower else "higher"
    out["iqm"] = stats.iqm(values)
    out["iqm_ci_low"], out["iqm_ci_high"] = stats.iqm_ci(values) or (None, None)
    censor = _censor_at(col, df)
    if col in CENSORED_AT:
        out["censor_at"] = censor
        out["censored"] = int(pd.isna(pd.Series(values, dtype=float)).sum())
        out["km_median"] = stats.km_median(values, censor)
    if base is None:
        return out
    ref = values_of(base, col)
    m, s, n = stats.mean_std(values)
    bm, bs, bn = stats.mean_std(ref)
    if m is not None and bm is not None:
        out["diff"] = m - bm
    out["diff_ci_low"], out["diff_ci_high"] = stats.diff_ci(values, ref) or (None, None)
    out["welch_ci_low"], out["welch_ci_high"] = stats.welch_ci(values, ref) or (None, None)
    a, b = values, ref
    if col in CENSORED_AT:  # a session that never got there is slower than every one that did
        a, b = _beyond_budget(values, ref, censor, _censor_at(col, base))
    out["p_better"] = stats.p_better(a, b, lower)
    ci = stats.p_better_ci(a, b, lower) or (None, None)
    out["p_better_ci_low"], out["p_better_ci_high"] = ci
    out["min_detectable_80"] = stats.min_detectable(s, n, bs, bn)
    if col in CENSORED_AT:
        out["logrank_p"] = stats.logrank_p(values, ref, censor, _censor_at(col, base))
    return out


INTERVAL_COLUMNS = ("better", "diff", "diff_ci_low", "diff_ci_high", "welch_ci_low",
                    "welch_ci_high", "p_better", "p_better_ci_low", "p_better_ci_high", "iqm",
                    "iqm_ci_low", "iqm_ci_high", "km_median", "censored", "censor_at",
                    "logrank_p", "min_detectable_80")  # fmt: skip


def _beyond_budget(a, b, budget_a, budget_b):
    """Both samples with their missing values (no event within the budget) set above every
    budget and every observed value, so that they rank last and tie with each other."""
    a = pd.Series(a, dtype=float).to_numpy()
    b = pd.Series(b, dtype=float).to_numpy()
    seen = np.concatenate([a[~np.isnan(a)], b[~np.isnan(b)]])
    top = max([x for x in (budget_a, budget_b) if x is not None] + list(seen) + [0.0]) + 1.0
    return np.where(np.isnan(a), top, a), np.where(np.isnan(b), top, b)


def _censor_at(col: str, df: pd.DataFrame) -> float | None:
    """The budget a session without ``col`` ran out of: E for E_t, N for k_s (None if unset)."""
    key = CENSORED_AT.get(col)
    if key is None or key not in df or df[key].isna().all():
        return None
    return float(df[key].max())


def thesis_power(tidy: pd.DataFrame, base_key) -> pd.DataFrame:
    """Adds the thesis's printed difference from its baseline row and the S per row at which
    Welch's test would detect it with 80% power, from its printed means and stds."""
    tidy["thesis_diff"] = np.nan
    tidy["thesis_S_80"] = pd.Series(pd.NA, index=tidy.index, dtype="Int64")
    if "thesis_mean" not in tidy:
        return tidy
    algo, omega = base_key
    base = tidy[(tidy["algorithm"] == algo) & tidy["omega"].isna()].set_index("metric")
    for i, r in tidy.iterrows():
        if r["metric"] not in base.index or (r["algorithm"] == algo and pd.isna(r["omega"])):
            continue
        b = base.loc[r["metric"]]
        if pd.isna(r["thesis_mean"]) or pd.isna(b["thesis_mean"]):
            continue
        d = float(r["thesis_mean"]) - float(b["thesis_mean"])
        tidy.at[i, "thesis_diff"] = d
        s1, s2 = r["thesis_std"], b["thesis_std"]
        if pd.notna(s1) and pd.notna(s2):
            tidy.at[i, "thesis_S_80"] = stats.sessions_needed(d, float(s1), float(s2))
    return tidy


def values_of(df: pd.DataFrame, col: str):
    """A metric's values in a row: one per session, or all of them for a pooled metric."""
    if col in POOLED:
        return np.concatenate(list(df[col])) if col in df and len(df) else np.array([])
    return df.get(col, [])


def cell(mean, std, n, sessions, dec, bold=False, thesis=False) -> Cell:
    """A mean ± std cell: ``N.A.`` without a mean, ``(n/S)`` where only n of S sessions have
    the metric, bold where significant, marked where it is the thesis's value."""
    if mean is None or (isinstance(mean, float) and np.isnan(mean)):
        return Cell("N.A.", thesis=thesis)
    text = f"{mean:.{dec}f}" if std is None or pd.isna(std) else f"{mean:.{dec}f} ± {std:.{dec}f}"
    if n < sessions:
        text += f" ({n}/{sessions})"
    return Cell(text, bold=bool(bold), thesis=thesis)


def _num(v, dec: int, sign: bool = False) -> str:
    if v is None or pd.isna(v):
        return "-"
    return f"{v:+.{dec}f}" if sign else f"{v:.{dec}f}"


def _interval(v, lo, hi, dec: int, sign: bool = False) -> str:
    text = _num(v, dec, sign)
    if text != "-" and lo is not None and pd.notna(lo):
        text += f" [{_num(lo, dec, sign)}, {_num(hi, dec, sign)}]"
    return text


def _p(p) -> str:
    return "-" if p is None or pd.isna(p) else f"{p:.2g}"


def stats_rows(tidy: pd.DataFrame, columns, paper: bool = False):
    """The header and lines of the intervals table: one line per (row, metric)."""
    has_iqm = bool(tidy["iqm"].notna().any())
    has_km = bool(tidy["metric"].isin(list(CENSORED_AT)).any())
    header = ["Algorithm", "Metric", "Δ vs baseline [bootstrap 95% CI]", "Welch 95% CI",
              "Welch p", "P(better) [95% CI]"]  # fmt: skip
    header += ["IQM [95% CI]"] * has_iqm + ["KM median (log-rank p)"] * has_km
    header += ["Δ detectable (80%)"]
    if paper:
        header += ["thesis Δ", "S for thesis Δ"]
    decimals = {col: dec for col, _head, dec in columns}
    heads = {col: head for col, head, _dec in columns}
    rows = []
    for _, r in tidy[tidy["metric"].isin(list(decimals))].iterrows():
        dec = decimals[r["metric"]]
        pb = r["p_better"]
        cells = [r["row"], heads[r["metric"]]]
        cells.append(_interval(r["diff"], r["diff_ci_low"], r["diff_ci_high"], dec, sign=True))
        lo, hi = r["welch_ci_low"], r["welch_ci_high"]
        cells.append("-" if pd.isna(lo) else f"[{_num(lo, dec, True)}, {_num(hi, dec, True)}]")
        cells.append(_p(r["p_value"]))
        cells.append(_interval(pb, r["p_better_ci_low"], r["p_better_ci_high"], 2))
        if has_iqm:
            cells.append(_interval(r["iqm"], r["iqm_ci_low"], r["iqm_ci_high"], dec))
        if has_km:
            km = "-"
            if r["metric"] in CENSORED_AT:
                km = _num(r["km_median"], dec)
                if km == "-" and r["n"] < r["sessions"]:
                    km = f"> {_num(r['censor_at'], 0)}" if pd.notna(r["censor_at"]) else "-"
                if pd.notna(r["logrank_p"]):
                    km += f" ({_p(r['logrank_p'])})"
            cells.append(km)
        cells.append(_num(r["min_detectable_80"], dec))
        if paper:
            cells.append(_num(r.get("thesis_diff"), dec, sign=True))
            s80 = r.get("thesis_S_80")
            cells.append("-" if s80 is None or pd.isna(s80) else str(int(s80)))
        rows.append(cells)
    return header, rows


def stats_caption(base: str, tidy: pd.DataFrame, columns, paper: bool) -> str:
    heads = {col: head for col, head, _dec in columns}
    lower = [heads[c] for c in heads if c in LOWER_IS_BETTER]
    text = (
        f"Against {base}: Δ, the difference of means with its 95% percentile-bootstrap "
        f"interval (sessions resampled within each row, {stats.RESAMPLES} resamples; below "
        "S = 10 it is too narrow, see the README) and Welch's t interval (close to nominal "
        "from S = 2); Welch p; P(better), the probability that a session of the row "
        "beats one of the baseline"
        + (f" (lower is better for {', '.join(lower)})" if lower else "")
        + ", with its bootstrap interval"
        + (
            f" ({', '.join(heads[c] for c in CENSORED_AT if c in heads)}: a session that never "
            "got there ranks below every one that did)"
            if any(c in heads for c in CENSORED_AT)
            else ""
        )
        + "; "
    )
    if tidy["iqm"].notna().any():
        text += "IQM, the interquartile mean across sessions (S >= 4); "
    budgets = {"E_t": "E episodes", "k_s": "N steps"}
    timed = [c for c in CENSORED_AT if c in heads]
    if timed:
        text += (
            "KM median, the Kaplan-Meier median with sessions that never got there censored at "
            "the budget ("
            + ", ".join(f"{budgets[c]} for {heads[c]}" for c in timed)
            + "; '> B': not reached by half of them within the budget B), and the log-rank p "
            "against the baseline; "
        )
    text += "Δ detectable: the smallest difference Welch's test finds with 80% power at this S"
    if paper:
        text += "; S for thesis Δ: sessions per row needed to detect the thesis's printed Δ"
    return text + "."


def grid(tidy: pd.DataFrame, columns, paper: bool = False):
    """The header and cells of a tidy table's rows, one column per ``(metric, header,
    decimals)`` (and its thesis value beside it with ``paper``), and the S of the caption."""
    uneven = tidy["sessions"].nunique() > 1  # rows with different S: show each row's S
    header = [Cell("Algorithm"), Cell("S")] if uneven else [Cell("Algorithm")]
    for _col, head, _dec in columns:
        header.append(Cell(head))
        if paper:
            header.append(Cell(f"{head} (thesis)", thesis=True))
    rows = []
    for label, g in tidy.groupby("row", sort=False):
        cells = [Cell(label), Cell(str(int(g["sessions"].iloc[0])))] if uneven else [Cell(label)]
        for col, _head, dec in columns:
            r = g[g["metric"] == col].iloc[0]
            cells.append(cell(r["mean"], r["std"], r["n"], r["sessions"], dec, r["significant"]))
            if paper:
                if pd.notna(r["thesis_mean"]):
                    cells.append(
                        cell(r["thesis_mean"], r["thesis_std"], 1, 1, dec, r["thesis_bold"], True)
                    )
                else:  # printed as N.A., or not in the thesis
                    cells.append(Cell("N.A." if r["thesis_printed"] else "", thesis=True))
        rows.append(cells)
    lo, hi = int(tidy["sessions"].min()), int(tidy["sessions"].max())
    n_sessions = f"{lo}-{hi}, per row in column S" if uneven else str(hi)
    return header, rows, n_sessions


# --- the thesis's tables as studies --------------------------------------------------------


def thesis_table(
    table: str, spec: TableSpec, runs: list[Run], root: Path, options: Options
) -> StudyTable:
    """A thesis table: mean ± std across sessions with Welch's bold marks (the thesis's values
    beside with ``options.paper``) and, with ``options.stats == "full"``, a second table of
    interval estimates, P(better), censored medians and power; its tidy data every column."""
    tidy = build_spec(table, spec, runs, Path(root))
    header, rows, n_sessions = grid(tidy, spec.columns, options.paper)
    base = algo_label(spec.baseline)
    caption = (
        f"Table {table}: {spec.title}. Mean ± std across sessions (S = {n_sessions}); bold: "
        f"Welch's t-test against {base} gives p < {ALPHA}; (n/S): sessions where the metric "
        "exists."
    )
    if any(col in POOLED for col, _h, _d in spec.columns):
        caption += (
            " Per track: the greedy returns on every evaluation track of every session pooled, "
            "Welch's test and the intervals on those (resampling track returns, not sessions: "
            "they speak for these snapshots, not for the method)."
        )
    if options.paper:
        caption += _scale_note(table, tidy, runs)
    shown = [Table(header, rows, caption)]
    if options.stats == "full":
        header, rows = stats_rows(tidy, spec.columns, options.paper)
        shown.append(Table(header, rows, stats_caption(base, tidy, spec.columns, options.paper)))
    return StudyTable(tuple(shown), Table.from_frame(tidy, CSV_FLOAT), frame=tidy)


def _scale_note(table: str, tidy: pd.DataFrame, runs: list[Run]) -> str:
    """A caption's sentence where the runs' S or E is not the thesis's (:data:`THESIS_SCALE`):
    the thesis's values beside ours are then of another scale (a reduced run, the demo)."""
    if table not in THESIS_SCALE:
        return ""
    thesis_s, thesis_e = THESIS_SCALE[table]
    sessions = sorted({int(n) for n in tidy["sessions"]})
    episodes = sorted({int(r.config["episodes"]) for r in runs if "episodes" in r.config})
    if sessions == [thesis_s] and episodes in ([thesis_e], []):
        return ""

    def shown(values: list[int]) -> str:  # sorted, distinct
        return f"{values[0]:,}" if len(values) == 1 else f"{values[0]:,}-{values[-1]:,}"

    ours = f"S = {shown(sessions)}" + (f", E = {shown(episodes)}" if episodes else "")
    return (
        f" These runs are at {ours}; the thesis's values beside them at S = {thesis_s}, "
        f"E = {thesis_e:,}: another scale, compare with care."
    )


def thesis_study(
    table: str, spec: TableSpec, figures: tuple[Figure, ...] = (), order: float = 100.0
) -> Study:
    """The :class:`~ctrl_bench.studies.base.Study` of a thesis table: key ``table``, the runs
    ``spec.select`` chooses."""
    return Study(
        key=table,
        title=f"Table {table}: {spec.title}",
        help=f"Table {table}: {spec.title}",
        select=spec.select,
        table=partial(thesis_table, table, spec),
        figures=figures,
        order=order,
    )


# --- any study by its key ------------------------------------------------------------------


def study_table(
    key: str, root: Path, options: Options | None = None, found: Found | None = None
) -> StudyTable:
    """The :class:`~ctrl_bench.studies.table.StudyTable` of the study ``key`` from the runs
    under ``root`` (or ``found``, already read there)."""
    options = options or Options()
    if options.stats not in STATS:
        raise TableError(f"stats={options.stats!r}: choose one of {', '.join(STATS)}")
    return registry.get(key).build(found or Found(Path(root)), options)


def build(table: str, root: Path) -> pd.DataFrame:
    """A study's tidy data frame (a thesis table: one line per (row, metric) with mean, std,
    n, p-value, interval estimates and thesis values)."""
    return study_table(table, root).frame


def render(
    table: str,
    root: Path,
    fmt: str = "md",
    paper: bool = False,
    stats_shown: str = "full",
    baseline: str | None = None,
) -> str:
    """A study's table as Markdown (``md``), LaTeX (``tex``) or the tidy CSV (``csv``, every
    column). ``stats_shown``: ``welch`` (mean ± std, Welch's test as bold) or ``full`` (and a
    second table of interval estimates, P(better), censored medians and power); ``baseline``:
    for a study without a fixed baseline (``study``)."""
    if fmt not in ("md", "tex", "csv"):
        raise TableError(f"format={fmt!r}: one of md, tex, csv")
    doc = study_table(table, root, Options(paper=paper, stats=stats_shown, baseline=baseline))
    return doc.render(fmt)
