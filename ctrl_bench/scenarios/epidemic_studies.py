"""The epidemic's studies (Chapter 6): Table 6.2 (the scenarios over the Monte Carlo samples,
one run of samples per scenario) and Figures 6.3-6.4 (the shares per region and day).

Found by :mod:`ctrl_bench.studies.registry` (a ``*_studies`` module beside its scenario,
exposing ``STUDIES``). The epidemic's rows are its scenarios, the tutors (``tutor.name``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench.results import TableError, check_one_config
from ctrl_bench.studies.base import Figure, Found, Select, Study
from ctrl_bench.studies.table import Cell, StudyTable, Table
from ctrl_bench.tables import CSV_FLOAT, cell, paper_values

ENV = "epidemic"
SAMPLES = Select(env=ENV, samples=True)

# --- Table 6.2: the epidemic's scenarios over the Monte Carlo samples --------------------------

EPIDEMIC_ROWS = {"regional": "Intermittent regional", "national": "Intermittent national",
                 "lockdown": "National lockdown", "open": "No measures"}  # fmt: skip
EPIDEMIC_COLUMNS = (("total_cases", "Total cases", 0), ("total_deaths", "Total deaths", 0),
                    ("max_hospitalized", "Max ICU patients", 0),
                    ("days_over_capacity", "Days over capacity", 0),
                    ("regions_over_capacity", "Regions over capacity", 2),
                    ("economic_cost_meur", "Economic cost [M euro]", 0))  # fmt: skip


def build_epidemic(root: Path, runs: list | None = None) -> pd.DataFrame:
    """Table 6.2 tidy: one line per (scenario, metric) with mean, std over the samples, n,
    and the thesis's printed mean and std.

    :param root: the folder searched for runs
    :param runs: the epidemic's runs of samples, already read there (None: all under ``root``)
    """
    runs = SAMPLES(Found(Path(root))) if runs is None else runs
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


def epidemic_table(runs, root, options) -> StudyTable:
    """Table 6.2: mean ± std over the samples of each scenario (the thesis's values beside
    with ``options.paper``)."""
    tidy = build_epidemic(root, runs)
    paper = options.paper
    header = [Cell("Scenario")]
    for _, title, _ in EPIDEMIC_COLUMNS:
        header += [Cell(title)] + ([Cell(f"{title} (thesis)", thesis=True)] if paper else [])
    lines = []
    for key, part in tidy.groupby("scenario", sort=False):
        cells = [Cell(EPIDEMIC_ROWS.get(key, key))]
        by = part.set_index("metric")
        for col, _, dec in EPIDEMIC_COLUMNS:
            r = by.loc[col]
            cells.append(cell(r["mean"], r["std"], 1, 1, dec))
            if paper:
                t = r["thesis_mean"]
                cells.append(
                    Cell("-", thesis=True)
                    if pd.isna(t)
                    else cell(t, r["thesis_std"], 1, 1, dec, thesis=True)
                )
        lines.append(cells)
    n = int(tidy["n"].iloc[0])
    params = tidy["params"].iloc[0]
    c_min = next((c for c in tidy["c_min"] if c is not None and not pd.isna(c)), "-")
    caption = (f"Table 6.2: the scenarios over one year, mean ± std over {n} samples "
               f"(env.params={params}, regional and national C_min = {c_min}).")  # fmt: skip
    shown = Table(header, lines, caption)
    return StudyTable((shown,), Table.from_frame(tidy, CSV_FLOAT), frame=tidy)


def epidemic_row(config: dict) -> tuple[tuple, str] | None:
    """A run's row on the report page: its scenario (tutor), in Table 6.2's order."""
    if config["env"].get("name") != ENV:
        return None
    tutor = str((config.get("tutor") or {}).get("name"))
    order = list(EPIDEMIC_ROWS)
    rank = order.index(tutor) if tutor in order else len(order)
    return (rank, 0.0, tutor), EPIDEMIC_ROWS.get(tutor, tutor)


# --- Figures 6.3-6.4: runs of env=epidemic, their daily.csv ------------------------------------

EPIDEMIC_COLOURS = {"I": "tab:blue", "Q": "m", "ICU": "r", "R": "g", "D": "k"}
EPIDEMIC_LABELS = {"I": "infected", "Q": "quarantined", "ICU": "in ICU (0.1 H)",
                   "R": "recovered", "D": "deceased"}  # fmt: skip


def _epidemic_run(runs, tutor: str, figure: str):
    found = [r for r in runs if r.config["env"].get("name") == ENV
             and r.config["tutor"].get("name") == tutor and r.daily is not None]  # fmt: skip
    if not found:
        raise TableError(f"no env=epidemic run of tutor {tutor} with daily.csv for Figure {figure}")
    return found[0]


def _epidemic_panel(ax, stats, region, shares, title, capacity=None):
    rows = stats[stats["region"] == region]
    day = rows["day"].to_numpy()
    for k in shares:
        m, s = rows[f"{k}_mean"].to_numpy(), rows[f"{k}_std"].to_numpy()
        ax.plot(day, m, color=EPIDEMIC_COLOURS[k], lw=1, label=EPIDEMIC_LABELS[k])
        low = np.maximum(m - 2 * s, 0.0)  # a share is never negative
        ax.fill_between(day, low, m + 2 * s, color=EPIDEMIC_COLOURS[k], alpha=0.25, lw=0)
    if capacity is not None:
        ax.axhline(capacity, color="k", ls="--", lw=0.8, label="ICU capacity T^H / N")
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)
    ax.grid(alpha=0.3)


def _epidemic_grid(fig, run, shares, national_runs):
    from ctrl_bench.results import daily_stats
    from ctrl_bench.scenarios.epidemic import NATIONAL, load_data

    data = load_data()
    stats = daily_stats(run)
    axes = fig.subplots(5, 5)
    for ax in axes.flat[len(data.regions) + len(national_runs) :]:
        ax.axis("off")
    for i, region in enumerate(data.regions):
        _epidemic_panel(axes.flat[i], stats, region, shares, region.capitalize(),
                        data.icu_beds[i] / data.population[i])  # fmt: skip
    for j, (title, r) in enumerate(national_runs):
        ax = axes.flat[len(data.regions) + j]
        _epidemic_panel(ax, daily_stats(r), NATIONAL, shares, title,
                        data.icu_beds.sum() / data.population.sum())  # fmt: skip
    axes.flat[0].legend(fontsize=5, loc="upper right")
    n = int(run.samples.shape[0])
    for ax in axes[-1]:
        ax.set_xlabel("day from 3 May 2020", fontsize=6)
    return n


def fig_6_3(runs, fig):
    """Intermittent regional measures: I, Q and ICU shares per region (mean ± 2 std over the
    samples, the ICU capacity dashed), the country under them, and under national measures."""
    regional = _epidemic_run(runs, "regional", "6.3")
    national = _epidemic_run(runs, "national", "6.3")
    n = _epidemic_grid(fig, regional, ("I", "Q", "ICU"),
                       [("Italy, regional measures", regional),
                        ("Italy, national measures", national)])  # fmt: skip
    fig.suptitle(f"Figure 6.3: intermittent regional measures, mean ± 2 std over {n} samples",
                 fontsize=10)  # fmt: skip


def fig_6_4(runs, fig):
    """National lockdown all year: every share per region and for the country."""
    lockdown = _epidemic_run(runs, "lockdown", "6.4")
    n = _epidemic_grid(fig, lockdown, ("I", "Q", "ICU", "R", "D"),
                       [("Italy, national lockdown", lockdown)])  # fmt: skip
    fig.suptitle(f"Figure 6.4: national lockdown, mean ± 2 std over {n} samples", fontsize=10)


def _epidemic_figure(key, draw, help):
    return Figure(key, draw, help, reads="samples", whole=True, size=(14, 11), dpi=110,
                  rect=(0, 0, 1, 0.97))  # fmt: skip


STUDIES = (
    Study(
        key="6.2",
        title="Table 6.2: the epidemic's scenarios over the Monte Carlo samples",
        help="Table 6.2: the epidemic's scenarios over the Monte Carlo samples",
        select=SAMPLES,
        table=epidemic_table,
        figures=(
            _epidemic_figure("6.3", fig_6_3, "epidemic: intermittent regional measures"),
            _epidemic_figure("6.4", fig_6_4, "epidemic: national lockdown all year"),
        ),
        order=30,
        rows=epidemic_row,
    ),
)
