"""The held-out test of the tabular calibration (results/tabular/calibration/PROTOCOL.md):
every cell of Tables 5.1-5.4 against the thesis (z-score with both standard errors; within
the thesis's mean +- 2 std or not) and the thesis's six claims, each with its verdict from the
Welch 95% interval of the difference from QL, for the a-priori tables (results/tabular/) and
the calibrated ones (results/tabular/calibration/heldout/). Reads the tables' CSVs only.

    python results/calibration_heldout.py --output results/tabular/calibration/heldout.md
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent / "tabular"
TABLES = ("5.1", "5.2", "5.3", "5.4")
THESIS_S = 10
# (claim, table, row, metric, the direction the thesis claims: -1 lower than QL, +1 higher)
CLAIMS = [
    ("1. CTQL reaches E_t sooner", "5.1", "CTQL", "E_t", -1),
    ("1. pCTQL(0.05) reaches E_t sooner", "5.1", "pCTQL (ω = 0.05)", "E_t", -1),
    *[
        (f"2. {row} earns more ({m})", "5.1", row, m, +1)
        for row in ("CTQL", "pCTQL (ω = 0.001)", "pCTQL (ω = 0.005)", "pCTQL (ω = 0.01)")
        for m in ("J_avg", "J_avg_t")
    ],
    ("3. pCTQL(0.1) earns less (J_avg)", "5.1", "pCTQL (ω = 0.1)", "J_avg", -1),
    ("3. pCTQL(0.1) earns less (J_avg,t)", "5.1", "pCTQL (ω = 0.1)", "J_avg_t", -1),
    *[
        (f"4. {row} earns more (J_avg, reward 3.9)", "5.2", row, "J_avg", +1)
        for row in (f"pCTQL (ω = {w})" for w in ("0.001", "0.005", "0.01", "0.05", "0.1"))
    ],
    ("5. CTQL has a lower e_s/x_max", "5.3", "CTQL", "e_s_over_xmax", -1),
    ("6. pCTQL(0.01) has a lower e_s/x_max (reward 3.9)", "5.4", "pCTQL (ω = 0.01)",
     "e_s_over_xmax", -1),
]  # fmt: skip


def load(folder: Path, table: str) -> pd.DataFrame:
    return pd.read_csv(folder / f"table{table.replace('.', '_')}.csv").set_index(["row", "metric"])


def z_score(r) -> float | None:
    if pd.isna(r["mean"]) or pd.isna(r["thesis_mean"]):
        return None
    s = r["std"] if pd.notna(r["std"]) else r["thesis_std"]
    n = max(int(r["n"]), 1)
    return (r["mean"] - r["thesis_mean"]) / math.sqrt(s**2 / n + r["thesis_std"] ** 2 / THESIS_S)


def within(r) -> bool | None:
    if pd.isna(r["mean"]) or pd.isna(r["thesis_mean"]) or pd.isna(r["thesis_std"]):
        return None
    return abs(r["mean"] - r["thesis_mean"]) <= 2 * r["thesis_std"]


def verdict(r, direction: int) -> str:
    lo, hi = r["welch_ci_low"], r["welch_ci_high"]
    if pd.isna(lo):
        return "undecided (no interval)"
    if (direction < 0 and hi < 0) or (direction > 0 and lo > 0):
        return "holds"
    if (direction < 0 and lo > 0) or (direction > 0 and hi < 0):
        return "contradicted"
    return "undecided"


def _d(r) -> str:
    if pd.isna(r["diff"]):
        return "-"
    if pd.isna(r["welch_ci_low"]):
        return f"{r['diff']:+.1f}"
    return f"{r['diff']:+.1f} [{r['welch_ci_low']:+.1f}, {r['welch_ci_high']:+.1f}]"


def _m(r) -> str:
    z = z_score(r)
    if pd.isna(r["mean"]):
        return "N.A."
    return f"{r['mean']:.1f}" + ("" if z is None else f" ({z:+.1f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", type=Path, required=True)
    out = ap.parse_args().output
    prior, cal = ROOT, ROOT / "calibration" / "heldout"
    lines = [
        "# Held-out test: the tutored rows under the calibrated setting",
        "",
        "Per cell: our mean (its z-score against the thesis, both standard errors); `in`: "
        "within the thesis's mean ± 2 std. A-priori: `results/tabular/` (seed 0, chapter 4's "
        "parameters). Calibrated: `heldout/` (seed 3, the chosen setting of `calibration.md`). "
        "The QL rows were fitted (calibrated column); every other row is held out. Built by "
        "`results/calibration_heldout.py` from the tables' CSVs.",
        "",
        "## The thesis's claims (Welch 95% interval of the difference from QL)",
        "",
        "| claim | a priori: Δ [95% CI] | verdict | calibrated: Δ [95% CI] | verdict |",
        "|---|---|---|---|---|",
    ]
    for claim, table, row, metric, direction in CLAIMS:
        a, c = load(prior, table).loc[(row, metric)], load(cal, table).loc[(row, metric)]
        lines.append(
            f"| {claim} | {_d(a)} | {verdict(a, direction)} | {_d(c)} | {verdict(c, direction)} |"
        )
    lowest = [("5.3", "CTQL"), ("5.4", "pCTQL (ω = 0.01)")]  # claims 5 and 6 as printed: lowest
    lines += [
        "",
        "Claims 5 and 6 say *lowest*: the row of lowest mean e_s/x_max in each table.",
        "",
        "| table | the thesis's lowest | a priori: lowest (mean) | calibrated: lowest (mean) |",
        "|---|---|---|---|",
    ]
    for table, row in lowest:
        cells = []
        for folder in (prior, cal):
            e = load(folder, table).xs("e_s_over_xmax", level="metric")["mean"]
            cells.append(
                f"{e.idxmin()} ({e.min():.2f})" + (" = the claim" if e.idxmin() == row else "")
            )
        lines.append(f"| {table} | {row} | {cells[0]} | {cells[1]} |")
    share = {"a priori": [0, 0], "calibrated": [0, 0], "held out, a priori": [0, 0],
             "held out, calibrated": [0, 0]}  # fmt: skip
    cells = [
        "## Every cell",
        "",
        "| table | row | metric | thesis | a priori (z) | in | calibrated (z) | in |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for table in TABLES:
        a_t, c_t = load(prior, table), load(cal, table)
        for key, a in a_t.iterrows():
            if pd.isna(a["thesis_mean"]) or key not in c_t.index:
                continue
            c = c_t.loc[key]
            wa, wc = within(a), within(c)
            held = key[0] != "QL"
            for name, w in (("a priori", wa), ("calibrated", wc)):
                if w is not None:
                    share[name][0] += w
                    share[name][1] += 1
                    if held:
                        share[f"held out, {name}"][0] += w
                        share[f"held out, {name}"][1] += 1
            yes = {True: "yes", False: "no", None: "-"}
            cells.append(
                f"| {table} | {key[0]} | {key[1]} | {a['thesis_mean']:g} ± {a['thesis_std']:g} "
                f"| {_m(a)} | {yes[wa]} | {_m(c)} | {yes[wc]} |"
            )
    lines += [
        "",
        "## Cells within the thesis's mean ± 2 std",
        "",
        "| tables | cells in |",
        "|---|---|",
        *[f"| {k} | {v[0]} of {v[1]} |" for k, v in share.items()],
        "",
        *cells,
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
