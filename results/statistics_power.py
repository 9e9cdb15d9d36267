"""Which of the thesis's printed differences its own sample size could detect: for every
tutored cell of Tables 5.1-5.10, the thesis's difference from its baseline row, the sessions
per row Welch's test needs to find it with 80% power (from the thesis's printed means and
stds; the tables' ``thesis_S_80``), against the S the thesis ran, and the smallest difference
our runs can detect. Reads the committed tables' CSVs; writes a Markdown page.

    python results/statistics_power.py --output results/statistics/power.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent
# table -> (its CSV, the S the thesis ran: 10 tabular sessions, 3 deep, 2 for car racing)
TABLES = {
    "5.1": ("tabular/table5_1.csv", 10),
    "5.2": ("tabular/table5_2.csv", 10),
    "5.3": ("tabular/table5_3.csv", 10),
    "5.4": ("tabular/table5_4.csv", 10),
    "5.5": ("deep/table5_5.csv", 3),
    "5.6": ("deep/table5_6.csv", 3),
    "5.7": ("deep/table5_7.csv", 3),
    "5.8": ("deep/table5_8.csv", 3),
    "5.9": ("carracing/table5_9.csv", 2),
    "5.10": ("carracing/table5_10.csv", 2),
}
TUTORED = ("ctql", "pctql", "ctdqn")


def _f(v, dec=1, sign=False) -> str:
    if pd.isna(v):
        return "-"
    return f"{float(v):+.{dec}f}" if sign else f"{float(v):.{dec}f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", type=Path, required=True)
    out = ap.parse_args().output
    lines = [
        "# What the thesis's sample sizes can test",
        "",
        "Per tutored cell of Tables 5.1-5.10 with a printed value in both the cell and its "
        "baseline row: the thesis's difference Δ, the sessions per row (S) at which Welch's "
        "test (two-sided, alpha = 0.05) finds a true difference of that size with 80% power "
        "given the thesis's printed stds, and whether the thesis's own S reaches it; beside "
        "them our difference with its Welch 95% interval and the smallest difference our S "
        "detects at 80% power. Built by `results/statistics_power.py` from the tables' CSVs.",
        "",
    ]
    summary = ["| table | thesis's S | cells | testable at the thesis's S |", "|---|---|---|---|"]
    detail = [
        "| table | row | metric | thesis Δ | S for 80% | testable | our Δ [Welch 95% CI] | "
        "our detectable Δ |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for table, (csv, s_thesis) in TABLES.items():
        path = ROOT / csv
        if not path.exists():
            continue
        df = pd.read_csv(path)
        df = df[df["algorithm"].isin(TUTORED) & df["thesis_diff"].notna()]
        needed = pd.to_numeric(df["thesis_S_80"], errors="coerce")
        ok = needed.notna() & (needed <= s_thesis)
        names = [f"{r} {m}" for r, m in zip(df.loc[ok, "row"], df.loc[ok, "metric"], strict=True)]
        summary.append(
            f"| {table} | {s_thesis} | {len(df)} | {int(ok.sum())}"
            + (f": {', '.join(names)}" if names else "")
            + " |"
        )
        for (_, r), n, good in zip(df.iterrows(), needed, ok, strict=True):
            ci = (
                f"{_f(r['diff'], sign=True)} [{_f(r['welch_ci_low'], sign=True)}, "
                f"{_f(r['welch_ci_high'], sign=True)}]"
                if pd.notna(r["welch_ci_low"])
                else _f(r["diff"], sign=True)
            )
            detail.append(
                f"| {table} | {r['row']} | {r['metric']} | {_f(r['thesis_diff'], sign=True)} | "
                f"{'-' if pd.isna(n) else int(n)} | {'yes' if good else 'no'} | {ci} | "
                f"{_f(r['min_detectable_80'])} |"
            )
    text = "\n".join(lines + summary + ["", "## Every cell", ""] + detail) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)


if __name__ == "__main__":
    main()
