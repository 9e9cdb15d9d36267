"""Tables 5.1-5.10 from run directories: one row per algorithm and omega, Welch vs the baseline;
the claims of Section 4.3.1 (mpQL) and 5.4.1 (herding); and :func:`render_study`, the same kind
of table for a study of any env.

Everything is computed from the results files of each run (``config.yaml``, ``episodes.csv``
or ``episodes.csv.gz``, ``control.csv``), so a table can always be rebuilt without training.
Reading and checking them is :mod:`ctrl_bench.results`'s work.
"""

from __future__ import annotations

from dataclasses import dataclass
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
    config_value,
    find_runs,
    greedy_errors,
    row_key,
    row_label,
    row_order,
)

ALPHA = 0.05  # significance level of the bold marks
LOWER_IS_BETTER = ("E_t", "k_s", "e_s", "e_s_over_xmax")  # P(better) reads these downwards
# times to an event that may never come: censored at the budget (E episodes, N steps)
CENSORED_AT = {"E_t": "episodes", "k_s": "steps"}
STATS = ("welch", "full")  # how much a Markdown table shows; the CSV always holds everything


@dataclass(frozen=True)
class TableSpec:
    title: str
    kind: str  # a key of METRICS
    env: str
    reward: str | None  # the pendulum's reward variant; None where the env has one reward
    algos: tuple[str, ...]
    baseline: str = "ql"


TABLES = {
    "5.1": TableSpec(
        "Learning metrics, inverted pendulum, reward (3.8)",
        "learning",
        "pendulum",
        "prize",
        ("ql", "ctql", "pctql", "tutor", "random"),
    ),
    "5.2": TableSpec(
        "Learning metrics, inverted pendulum, reward (3.9)",
        "learning",
        "pendulum",
        "gym",
        ("ql", "pctql", "tutor", "random"),
    ),
    "5.3": TableSpec(
        "Control metrics, inverted pendulum, reward (3.8)",
        "control",
        "pendulum",
        "prize",
        ("ql", "ctql", "pctql", "tutor", "random"),
    ),
    "5.4": TableSpec(
        "Control metrics, inverted pendulum, reward (3.9)",
        "control",
        "pendulum",
        "gym",
        ("ql", "pctql", "tutor", "random"),
    ),
    "5.5": TableSpec(
        "Learning metrics, inverted pendulum, DQN and CT-DQN, reward (3.9)",
        "learning_deep",
        "pendulum",
        "gym",
        ("dqn", "ctdqn", "tutor", "random"),
        baseline="dqn",
    ),
    "5.6": TableSpec(
        "Control metrics, inverted pendulum, DQN and CT-DQN, reward (3.9)",
        "control_deep",
        "pendulum",
        "gym",
        ("dqn", "ctdqn", "tutor", "random"),
        baseline="dqn",
    ),
    "5.7": TableSpec(
        "Learning metrics, lunar lander, DQN and CT-DQN",
        "learning_deep",
        "lunar",
        None,
        ("dqn", "ctdqn", "tutor", "random"),
        baseline="dqn",
    ),
    "5.8": TableSpec(
        "Control metrics, lunar lander, DQN and CT-DQN",
        "control_deep",
        "lunar",
        None,
        ("dqn", "ctdqn", "tutor", "random"),
        baseline="dqn",
    ),
    "5.9": TableSpec(
        "Learning metrics, car racing, DQN and CT-DQN",
        "learning_car",
        "carracing",
        None,
        ("dqn", "ctdqn", "tutor", "random"),
        baseline="dqn",
    ),
    "5.10": TableSpec(
        "Control metrics, car racing, DQN and CT-DQN",
        "control_car",
        "carracing",
        None,
        ("dqn", "ctdqn", "tutor", "random"),
        baseline="dqn",
    ),
}
# what ``ctrl-bench table`` takes: a thesis table, or a study's own table (the studies'
# registry will own this list)
CHOICES = [*sorted(TABLES), "6.2", "mpql", "herding", "study"]
CHOICES_HELP = (
    "table number, or mpql (4.3.1) or herding (5.4.1): the claims of those studies; "
    "study: learning and control metrics of every row under --runs (any env)"
)

# (column, header, decimals)
METRICS = {
    "learning": [("E_t", "E_t", 0), ("J_avg", "J_avg", 0), ("J_avg_t", "J_avg,t", 0)],
    "control": [
        ("k_s", "k_s", 0),
        ("e_s_over_xmax", "e_s/x_max (%)", 1),
        ("J_greedy", "J^pi_g", 0),
    ],
    "learning_deep": [("E_t", "E_t", 0), ("J_avg", "J_avg", 1), ("J_avg_t", "J_avg,t", 1)],
    "control_deep": [("k_s", "k_s", 0), ("e_s", "e_s", 2), ("J_greedy", "J^pi_g", 1)],
    # car racing has no goal condition (3.3.3): E_t, J_avg,t, k_s and e_s do not exist
    "learning_car": [("J_avg", "J_avg", 1)],
    # J^pi_g: each session's mean over the evaluation tracks, then across sessions; per track:
    # every (session, track) return pooled, the spread a reader of Table 5.10 sees
    "control_car": [("J_greedy", "J^pi_g", 1), ("J_greedy_tracks", "J^pi_g per track", 1)],
}
POOLED = ("J_greedy_tracks",)  # metrics whose cells hold several values per session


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


def collect(spec: TableSpec, runs: list[Run]) -> dict:
    """Per-row session metrics of the runs that belong to a table, keyed by row."""
    mine = []
    for run in runs:
        env = run.config["env"]
        if env.get("name") != spec.env or (spec.reward and env.get("reward") != spec.reward):
            continue
        if row_key(run.config)[0] in spec.algos:
            mine.append(run)
    return by_row(mine)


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


def build(table: str, root: Path) -> pd.DataFrame:
    """A tidy table: one line per (row, metric) with mean, std, n, p-value and thesis values."""
    spec = TABLES[table]
    groups = collect(spec, find_runs(root))
    if not groups:
        raise TableError(
            f"{root}: no runs for Table {table} (env={spec.env}, env.reward={spec.reward}, "
            f"algo in {', '.join(spec.algos)})"
        )
    base = groups.get((spec.baseline, None))
    paper = paper_values()
    paper = paper[paper["table"] == table]
    lines = []
    for key, df in groups.items():
        algo, omega = key
        for col, _header, _dec in METRICS[spec.kind]:
            values = _values(df, col)
            mean, std, n = stats.mean_std(values)
            p = None
            compared = base is not None and key != (spec.baseline, None) and col in base
            if compared:
                p = stats.welch_p(values, _values(base, col))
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
                    "metric": col,
                    "n": n,
                    "sessions": len(df),
                    "mean": mean,
                    "std": std,
                    "p_value": p,
                    "significant": p is not None and p < ALPHA,
                    **intervals(col, df, base if compared else None),
                    "thesis_printed": bool(len(pap)),
                    "thesis_mean": pap["mean"].iloc[0] if len(pap) else None,
                    "thesis_std": pap["std"].iloc[0] if len(pap) else None,
                    "thesis_bold": bool(pap["bold"].iloc[0]) if len(pap) else False,
                }
            )
    return thesis_power(pd.DataFrame(lines), (spec.baseline, None))


def intervals(col: str, df: pd.DataFrame, base: pd.DataFrame | None) -> dict:
    """A cell's interval estimates (:mod:`ctrl_bench.stats`): against the baseline's sessions
    ``base`` (None for the baseline row itself, or where there is none) the difference of means
    with its bootstrap and Welch 95% intervals, P(better) with its interval and the smallest
    difference Welch's test detects at 80% power; for every row the interquartile mean (S >= 4)
    and, for E_t and k_s, the Kaplan-Meier median with sessions censored at the budget and the
    log-rank p against the baseline."""
    values = _values(df, col)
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
    ref = _values(base, col)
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


def _values(df: pd.DataFrame, col: str):
    """A metric's values in a row: one per session, or all of them for a pooled metric."""
    if col in POOLED:
        return np.concatenate(list(df[col])) if col in df and len(df) else np.array([])
    return df.get(col, [])


def _cell(mean, std, n, sessions, dec, bold, fmt) -> str:
    if mean is None or (isinstance(mean, float) and np.isnan(mean)):
        return "N.A."
    text = f"{mean:.{dec}f}" if std is None or pd.isna(std) else f"{mean:.{dec}f} ± {std:.{dec}f}"
    if n < sessions:
        text += f" ({n}/{sessions})"
    if fmt == "tex":
        text = text.replace("±", r"$\pm$")
        return rf"\textbf{{{text}}}" if bold else text
    return f"**{text}**" if bold else text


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


def _stats_rows(tidy: pd.DataFrame, columns, paper: bool = False):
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


def _stats_caption(base: str, tidy: pd.DataFrame, columns, paper: bool) -> str:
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


def render(
    table: str, root: Path, fmt: str = "md", paper: bool = False, stats_shown: str = "full"
) -> str:
    """A table as Markdown (``md``), LaTeX (``tex``) or the tidy CSV (``csv``, every column).
    ``stats_shown``: ``welch`` (mean ± std, Welch's test as bold) or ``full`` (and a second
    table of interval estimates, P(better), censored medians and power)."""
    if stats_shown not in STATS:
        raise TableError(f"stats={stats_shown!r}: choose one of {', '.join(STATS)}")
    if table == "mpql":
        return render_mpql(Path(root), fmt)
    if table == "herding":
        return render_herding(Path(root), fmt)
    if table == "6.2":
        return render_epidemic(Path(root), fmt, paper)
    spec = TABLES[table]
    tidy = build(table, Path(root))
    if fmt == "csv":
        return tidy.to_csv(index=False, float_format="%.6g")
    header, rows, n_sessions = _grid(tidy, METRICS[spec.kind], fmt, paper)
    caption = (
        f"Table {table}: {spec.title}. Mean ± std across sessions (S = {n_sessions}); bold: "
        f"Welch's t-test against {algo_label(spec.baseline)} gives p < {ALPHA}; (n/S): sessions "
        "where the metric exists."
    )
    if any(col in POOLED for col, _h, _d in METRICS[spec.kind]):
        caption += (
            " Per track: the greedy returns on every evaluation track of every session pooled, "
            "Welch's test and the intervals on those (resampling track returns, not sessions: "
            "they speak for these snapshots, not for the method)."
        )
    text = _layout(header, rows, caption, fmt)
    if stats_shown == "full":
        header, rows = _stats_rows(tidy, METRICS[spec.kind], paper)
        text += "\n" + _layout(
            header,
            rows,
            _stats_caption(algo_label(spec.baseline), tidy, METRICS[spec.kind], paper),
            fmt,
        )
    return text


def _grid(tidy: pd.DataFrame, columns, fmt: str, paper: bool = False):
    """The header and cells of a tidy table's rows, one column per ``(metric, header,
    decimals)`` (and its thesis value beside it with ``paper``), and the S of the caption."""
    uneven = tidy["sessions"].nunique() > 1  # rows with different S: show each row's S
    header = ["Algorithm", "S"] if uneven else ["Algorithm"]
    for _col, head, _dec in columns:
        header.append(head)
        if paper:
            header.append(f"{head} (thesis)")
    rows = []
    for label, g in tidy.groupby("row", sort=False):
        cells = [label, str(int(g["sessions"].iloc[0]))] if uneven else [label]
        for col, _head, dec in columns:
            r = g[g["metric"] == col].iloc[0]
            cells.append(
                _cell(r["mean"], r["std"], r["n"], r["sessions"], dec, r["significant"], fmt)
            )
            if paper:
                if pd.notna(r["thesis_mean"]):
                    cells.append(
                        _cell(r["thesis_mean"], r["thesis_std"], 1, 1, dec, r["thesis_bold"], fmt)
                    )
                else:  # printed as N.A., or not in the thesis
                    cells.append("N.A." if r["thesis_printed"] else "")
        rows.append(cells)
    lo, hi = int(tidy["sessions"].min()), int(tidy["sessions"].max())
    n_sessions = f"{lo}-{hi}, per row in column S" if uneven else str(hi)
    return header, rows, n_sessions


TEX = {"%": r"\%", "_": r"\_", "^": r"\^{}", ">": "$>$", "<": "$<$", "Δ": r"$\Delta$",
       "ω": r"$\omega$", "≥": r"$\geq$", "#": r"\#", "&": r"\&"}  # fmt: skip


def _tex(text: str) -> str:
    """A cell's text for LaTeX: its special characters escaped (the markup :func:`_cell` wrote,
    ``\\textbf{..}`` and ``$\\pm$``, left as it is)."""
    return "".join(TEX.get(ch, ch) for ch in text)


def _layout(header: list[str], rows: list[list[str]], caption: str, fmt: str) -> str:
    """A Markdown table with its caption below, or a LaTeX tabular with it as a comment."""
    if fmt == "tex":
        header = [_tex(h) for h in header]
        rows = [[_tex(c) for c in r] for r in rows]
        caption = caption.replace("\n", " ")
        cols = "l" + "c" * (len(header) - 1)
        body = "\n".join(" & ".join(r) + r" \\" for r in rows)
        head = " & ".join(header) + r" \\"
        return (
            f"% {caption}\n\\begin{{tabular}}{{{cols}}}\n\\hline\n{head}\n\\hline\n{body}\n"
            "\\hline\n\\end{tabular}\n"
        )
    out = [f"| {' | '.join(header)} |", "|" + "|".join(["---"] * len(header)) + "|"]
    out += [f"| {' | '.join(r)} |" for r in rows]
    return "\n".join(out) + f"\n\n{caption}\n"


# --- a study of any env: one row per algorithm and omega, learning and control metrics ---------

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
    :func:`intervals`. ``baseline``: the algo of that row (its first row where it has several
    omegas); by default dqn where there is one, else the first row. A metric no session has
    (k_s and e_s on an env with no error signal) is left out."""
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
    groups = by_row(runs)
    if baseline is None:
        baseline = "dqn" if any(algo == "dqn" for algo, _ in groups) else next(iter(groups))[0]
    base_key = next((k for k in groups if k[0] == baseline), None)
    if base_key is None:
        algos = ", ".join(dict.fromkeys(algo for algo, _ in groups))
        raise TableError(f"{root}: no {baseline} runs for the baseline row (algos: {algos})")
    order = [base_key, *(k for k in groups if k != base_key)]
    lines = []
    for key in order:
        df = groups[key]
        for col, _header, _dec, kind in STUDY_METRICS:
            values = _values(df, col)
            mean, std, n = stats.mean_std(values)
            p = None
            ref = groups[base_key] if key != base_key else None
            if ref is not None:
                p = stats.welch_p(values, _values(ref, col))
            lines.append(
                {
                    "env": env[1] if env[1] is not None else env[0],
                    "row": row_label(key),
                    "algorithm": key[0],
                    "omega": key[1],
                    "baseline": key == base_key,
                    "kind": kind,
                    "metric": col,
                    "n": n,
                    "sessions": len(df),
                    "mean": mean,
                    "std": std,
                    "p_value": p,
                    "significant": p is not None and p < ALPHA,
                    **intervals(col, df, ref),
                }
            )
    tidy = pd.DataFrame(lines)
    present = tidy.groupby("metric", sort=False)["n"].transform("max") > 0
    return tidy[present].reset_index(drop=True)


def render_study(
    root: Path,
    fmt: str = "md",
    baseline: str | None = None,
    stats_shown: str = "full",
    runs: list[Run] | None = None,
) -> str:
    """:func:`build_study` as Markdown (``md``), LaTeX (``tex``) or the tidy CSV (``csv``);
    ``stats_shown`` as in :func:`render`; ``runs``: as in :func:`build_study`."""
    if stats_shown not in STATS:
        raise TableError(f"stats={stats_shown!r}: choose one of {', '.join(STATS)}")
    tidy = build_study(Path(root), baseline, runs)
    if fmt == "csv":
        return tidy.to_csv(index=False, float_format="%.6g")
    shown = set(tidy["metric"])
    columns = [(col, head, dec) for col, head, dec, _kind in STUDY_METRICS if col in shown]
    header, rows, n_sessions = _grid(tidy, columns, fmt)
    env = tidy["env"].iloc[0]
    base = tidy.loc[tidy["baseline"], "row"].iloc[0]
    title = f"Study: {env}, learning and control metrics against {base}"
    caption = (
        f"{env}: mean ± std across sessions (S = {n_sessions}); first row: the baseline; bold: "
        f"Welch's t-test against {base} gives p < {ALPHA}; (n/S): sessions where the metric "
        "exists."
    )
    table = _layout(header, rows, caption, fmt)
    if stats_shown == "full":
        header, rows = _stats_rows(tidy, columns)
        table += "\n" + _layout(header, rows, _stats_caption(base, tidy, columns, False), fmt)
    return f"% {title}\n{table}" if fmt == "tex" else f"{title}\n\n{table}"


# --- Section 4.3.1: the two claims of minimal-performance Q-learning --------------------------


def mpql_sessions(root: Path) -> pd.DataFrame:
    """Per mpQL session: when exploration stopped, and when the greedy rollout entered G."""
    runs = [r for r in find_runs(Path(root)) if r.config["algo"]["name"] == "mpql"]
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


def render_mpql(root: Path, fmt: str = "md") -> str:
    df = mpql_sessions(root)
    if fmt == "csv":
        return df.to_csv(index=False, float_format="%.6g")
    na = lambda v: "N.A." if v is None or pd.isna(v) else f"{v:.0f}"  # noqa: E731
    lines = [
        "| session | last exploring episode | exploratory share, last episode | "
        "greedy: first k in G | greedy: in G from k | e_s from there |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in df.iterrows():
        e_s = "N.A." if pd.isna(r["e_s_after"]) else f"{r['e_s_after']:.3f}"
        lines.append(
            f"| {r['session']} | {r['last_exploring_episode']} "
            f"| {100 * r['explore_share_last']:.1f}% | {na(r['k_enter'])} | {na(r['k_stay'])} "
            f"| {e_s} |"
        )
    n = len(df)
    c1, c2 = int(df["claim1"].sum()), int(df["claim2"].sum())
    d_bar, k_s = df["d_bar"].iloc[0], df["k_s"].iloc[0]
    lines += [
        "",
        f"Claim 1 (exploration falls to zero in every session): {c1}/{n} sessions explore on "
        "no step of their last episode"
        + (
            f"; exploration stopped by episode {df['last_exploring_episode'].max()}." if c1 else "."
        ),
        f"Claim 2 (every trained greedy controller is within d_bar = {d_bar:g} of the goal "
        f"before k_s = {k_s}, and stays): {c2}/{n} sessions"
        + (f"; the latest enters for good at k = {df['k_stay'].max():.0f}." if c2 == n else "."),
    ]
    return "\n".join(lines) + "\n"


# --- Section 5.4.1: the four claims of the herding study ---------------------------------------


def _herding_runs(root: Path, algo: str) -> list[Run]:
    runs = [
        r
        for r in find_runs(Path(root))
        if r.config["env"].get("name") == "herding" and r.config["algo"]["name"] == algo
    ]
    for r in runs:  # the claims name each run's E
        config_value(r, "episodes", whole=True)
    return runs


def _reached(run: Run) -> tuple[int, int, list[float]]:
    """Sessions whose greedy rollout brought the target into G and kept it, and their times."""
    dt = float(config_value(run, "env.dt"))
    k_s = run.control["k_s"]
    times = [float(k) * dt for k in k_s if pd.notna(k)]
    return len(times), len(k_s), times


def render_herding(root: Path, fmt: str = "md") -> str:
    """The thesis's four herding claims against our runs (one run per algo under ``root``)."""
    rows = []

    def fmt_times(ts):
        return ", ".join(f"{t:.1f}" for t in ts) if ts else "-"

    for algo, claim in (
        ("tutor", "the tutor alone fails to bring the target into the goal region"),
        ("ql", "QL's greedy policy still fails after training"),
    ):
        runs = _herding_runs(root, algo)
        if not runs:
            rows.append((claim, "no run", ""))
            continue
        run = min(runs, key=lambda r: r.config["episodes"])
        n, s, ts = _reached(run)
        rows.append(
            (
                claim,
                f"{n}/{s} sessions reach the goal (E = {run.config['episodes']})",
                f"settling time (s): {fmt_times(ts)}",
            )
        )
    runs = _herding_runs(root, "ctql")
    if runs:
        run = min(runs, key=lambda r: r.config["episodes"])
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
    if fmt == "csv":
        return pd.DataFrame(rows, columns=["claim", "ours", "detail"]).to_csv(index=False)
    out = ["| thesis's claim | what we measured | detail |", "|---|---|---|"]
    out += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(out) + "\n"


# --- Table 6.2: the epidemic's scenarios over the Monte Carlo samples --------------------------

EPIDEMIC_ROWS = {"regional": "Intermittent regional", "national": "Intermittent national",
                 "lockdown": "National lockdown", "open": "No measures"}  # fmt: skip
EPIDEMIC_COLUMNS = (("total_cases", "Total cases", 0), ("total_deaths", "Total deaths", 0),
                    ("max_hospitalized", "Max ICU patients", 0),
                    ("days_over_capacity", "Days over capacity", 0),
                    ("regions_over_capacity", "Regions over capacity", 2),
                    ("economic_cost_meur", "Economic cost [M euro]", 0))  # fmt: skip


def build_epidemic(root: Path) -> pd.DataFrame:
    """Table 6.2 tidy: one line per (scenario, metric) with mean, std over the samples, n,
    and the thesis's printed mean and std."""
    from ctrl_bench.results import find_sample_runs

    runs = [r for r in find_sample_runs(Path(root)) if r.config["env"].get("name") == "epidemic"]
    if not runs:
        raise TableError(f"{root}: no runs of env=epidemic (samples.csv) for Table 6.2")
    groups: dict = {}
    for run in runs:
        groups.setdefault(run.config["tutor"].get("name"), []).append(run)
    paper = paper_values()
    paper = paper[paper["table"] == "6.2"].set_index(["algorithm", "metric"])
    rows = []
    order = list(EPIDEMIC_ROWS)
    for key in sorted(groups, key=lambda k: order.index(k) if k in order else 9):
        rs = groups[key]
        check_one_config(EPIDEMIC_ROWS.get(key, str(key)), rs)
        df = pd.concat([r.samples for r in rs], ignore_index=True)
        if df["sample"].duplicated().any():
            raise TableError(
                f"row {key}: a sample appears twice across {[str(r.path) for r in rs]}"
            )
        for col, _, _ in EPIDEMIC_COLUMNS:
            v = df[col].to_numpy(dtype=float)
            thesis = paper.loc[(key, col)] if (key, col) in paper.index else None
            rows.append({
                "scenario": key, "metric": col, "mean": float(v.mean()),
                "std": float(v.std(ddof=1)) if len(v) > 1 else None, "n": len(v),
                "params": rs[0].config["env"].get("params"),
                "c_min": rs[0].config["tutor"].get("c_min"),
                "thesis_mean": None if thesis is None else thesis["mean"],
                "thesis_std": None if thesis is None else thesis["std"],
            })  # fmt: skip
    return pd.DataFrame(rows)


def render_epidemic(root: Path, fmt: str = "md", paper: bool = False) -> str:
    """Table 6.2: mean ± std over the samples of each scenario (the thesis's values beside)."""
    tidy = build_epidemic(root)
    if fmt == "csv":
        return tidy.to_csv(index=False, float_format="%.6g")
    header = ["Scenario"]
    for _, title, _ in EPIDEMIC_COLUMNS:
        header += [title] + ([f"{title} (thesis)"] if paper else [])
    lines = []
    for key, part in tidy.groupby("scenario", sort=False):
        cells = [EPIDEMIC_ROWS.get(key, key)]
        by = part.set_index("metric")
        for col, _, dec in EPIDEMIC_COLUMNS:
            r = by.loc[col]
            cells.append(_cell(r["mean"], r["std"], 1, 1, dec, False, fmt))
            if paper:
                t = r["thesis_mean"]
                cells.append(
                    "-" if pd.isna(t) else _cell(t, r["thesis_std"], 1, 1, dec, False, fmt)
                )
        lines.append(cells)
    n = int(tidy["n"].iloc[0])
    params = tidy["params"].iloc[0]
    c_min = next((c for c in tidy["c_min"] if c is not None and not pd.isna(c)), "-")
    caption = (f"Table 6.2: the scenarios over one year, mean ± std over {n} samples "
               f"(env.params={params}, regional and national C_min = {c_min}).")  # fmt: skip
    return _layout(header, lines, caption, fmt)
