"""What tutor quality buys: CT-DQN's gain over DQN on the lunar lander against the tutor's own
return (the thesis's closing conjecture, measured; ``results/beyond/tutor_quality/``).

    python results/tutor_quality.py [--output results/beyond/tutor_quality/README.md]

Reads the committed runs (trained by ``results/reproduce_tutor_quality.sh``): CT-DQN, omega =
0.05, S = 3, E = 1000, N = 1000, under each tutor of the ladder; DQN and the thesis's tutor are
Table 5.7's fast-engine rows (``results/deep/fast/runs/table5_7/``, the same config and seed),
and each tutor alone, 100 episodes, root seed 0. Writes the table (Markdown, and ``table.csv``
beside it) and ``gain.png``: the gain over DQN in J_avg and in J^pi_g, with Welch 95% intervals,
against the tutor's own mean return, with its 95% t-interval.

The verdict rule, committed (eba7579, 23:50 UTC) before the runs finished (00:02 UTC, their
run.json) and were read, and not changed since: the conjecture is *supported* on a metric
when the gains are in the order of the tutors' own returns (Spearman rho = 1 over the four
tutors: 1 chance in 24 if the order were random) and the best tutor's CT-DQN beats the worst's
(Welch p < 0.05); *contradicted* when the worst tutor's CT-DQN beats the best's (Welch p <
0.05); otherwise *not settled* at this S.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as st

from ctrl_bench import stats
from ctrl_bench.results import find_runs
from ctrl_bench.tables import session_metrics

ROOT = Path(__file__).resolve().parent
DIR = ROOT / "beyond" / "tutor_quality"
TABLE5_7 = ROOT / "deep" / "fast" / "runs" / "table5_7"
LADDER = {  # tutor.name -> its label, worst first (by design; the table sorts by measured return)
    "lunar_vertical_0.25": "thesis's, vertical gains 0.25x",
    "lunar_vertical_0.5": "thesis's, vertical gains 0.5x",
    "lunar_state_feedback": "thesis's (5.17)-(5.19)",
    "lunar_heuristic": "gymnasium's heuristic",
}
METRICS = [("J_avg", "J_avg", 1), ("E_t", "E_t", 0), ("J_avg_t", "J_avg,t", 1),
           ("J_greedy", "J^pi_g", 1)]  # fmt: skip
SHORT = {"lunar_vertical_0.25": "K_y x 0.25", "lunar_vertical_0.5": "K_y x 0.5",
         "lunar_state_feedback": "thesis", "lunar_heuristic": "heuristic"}  # fmt: skip
GAINS = ["J_avg", "J_greedy"]  # the figure's and the verdict's metrics (higher is better)
ALPHA = 0.05


def _sessions(runs) -> pd.DataFrame:
    return pd.concat([session_metrics(r) for r in runs], ignore_index=True)


def collect() -> tuple[pd.DataFrame, dict[str, pd.DataFrame], pd.DataFrame]:
    """(the tutors alone: name, mean, CI; CT-DQN's per-session metrics by tutor name and DQN's
    under "dqn"; the runs' provenance)."""
    learners = find_runs(DIR / "runs" / "ctdqn") + find_runs(TABLE5_7)
    rows: dict[str, list] = {}
    for run in learners:
        algo = run.config["algo"]["name"]
        if algo == "dqn":
            key = "dqn"
        elif algo == "ctdqn" and float(run.config["omega"]) == 0.05:
            key = run.config["tutor"]["name"]
        else:
            continue  # Table 5.7's other omegas
        rows.setdefault(key, []).append(run)
    missing = set(LADDER) - set(rows) | ({"dqn"} - set(rows))
    if missing:
        raise SystemExit(f"tutor_quality: no runs for {sorted(missing)}")
    sessions = {k: _sessions(v) for k, v in rows.items()}
    alone = []
    for run in find_runs(DIR / "runs" / "alone"):
        name = run.config["tutor"]["name"]
        ret = run.episodes["return"].to_numpy(float)
        half = st.t.ppf(0.975, len(ret) - 1) * ret.std(ddof=1) / np.sqrt(len(ret))
        alone.append({"tutor": name, "episodes": len(ret), "mean": ret.mean(), "half": half,
                      "landed": float(run.episodes["goal"].mean())})  # fmt: skip
    alone = pd.DataFrame(alone).set_index("tutor")
    if set(LADDER) - set(alone.index):
        raise SystemExit(f"tutor_quality: no tutor-alone runs for {set(LADDER) - set(alone.index)}")
    used = [r for rs in rows.values() for r in rs] + find_runs(DIR / "runs" / "alone")
    prov = pd.DataFrame(
        [{"run": str(r.path.relative_to(ROOT)), "commit": _commit(r.path)} for r in used]
    ).sort_values("run")
    return alone.loc[list(LADDER)], sessions, prov


def _commit(path: Path) -> str:
    import json

    rec = json.loads((path / "run.json").read_text())
    return str(rec.get("git_commit") or "?")[:10]


def gains(alone: pd.DataFrame, sessions: dict) -> pd.DataFrame:
    """One row per (tutor, metric): the tutor's return, CT-DQN's mean, the gain over DQN (the
    difference of means), its Welch 95% interval and p."""
    base = sessions["dqn"]
    out = []
    for name in alone.sort_values("mean").index:
        df = sessions[name]
        for col, _, _ in METRICS:
            a, b = df[col].to_numpy(float), base[col].to_numpy(float)
            m, s, n = stats.mean_std(a)
            bm, _, _ = stats.mean_std(b)
            lo, hi = stats.welch_ci(a, b) or (None, None)
            out.append({
                "tutor": name, "tutor_return": alone.loc[name, "mean"], "metric": col,
                "better": "lower" if col == "E_t" else "higher",  # E_t: of the sessions with one
                "mean": m, "std": s, "n": n, "sessions": len(a),
                "gain": None if m is None or bm is None else m - bm,
                "gain_ci_low": lo, "gain_ci_high": hi, "p_value": stats.welch_p(a, b),
            })  # fmt: skip
    return pd.DataFrame(out)


def verdict(alone: pd.DataFrame, sessions: dict, metric: str) -> tuple[str, str]:
    """The rule of the module's docstring on one metric: (verdict, the numbers behind it)."""
    order = alone.sort_values("mean").index.tolist()  # worst tutor first
    means = [stats.mean_std(sessions[t][metric].to_numpy(float))[0] for t in order]
    rho = st.spearmanr(alone.loc[order, "mean"], means).statistic
    worst = sessions[order[0]][metric].to_numpy(float)
    best = sessions[order[-1]][metric].to_numpy(float)
    p = stats.welch_p(best, worst)
    diff = stats.mean_std(best)[0] - stats.mean_std(worst)[0]
    if rho == 1.0 and p is not None and p < ALPHA and diff > 0:
        v = "supported"
    elif p is not None and p < ALPHA and diff < 0:
        v = "contradicted"
    else:
        v = "not settled"
    p_text = "N.A." if p is None else f"{p:.3f}"
    why = f"Spearman rho {rho:+.2f}; best tutor's CT-DQN minus worst's {diff:+.1f}, p = {p_text}"
    return v, why


def figure(table: pd.DataFrame, alone: pd.DataFrame, output: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(GAINS), figsize=(10, 4))
    heads = {"J_avg": "J_avg", "J_greedy": "J^pi_g"}
    for ax, metric in zip(axes, GAINS, strict=True):
        t = table[table["metric"] == metric].set_index("tutor")
        x = alone.loc[t.index, "mean"].to_numpy()
        xerr = alone.loc[t.index, "half"].to_numpy()
        y = t["gain"].to_numpy(float)
        yerr = np.vstack([y - t["gain_ci_low"].to_numpy(float), t["gain_ci_high"] - y])
        ax.errorbar(x, y, xerr=xerr, yerr=yerr, fmt="o", capsize=4)
        for i, (name, xi, yi) in enumerate(zip(t.index, x, y, strict=True)):
            ax.annotate(SHORT[name], (xi, yi), textcoords="offset points",
                        xytext=(6, 8 if i % 2 else -14), fontsize=8)  # fmt: skip
        ax.axhline(0.0, color="grey", lw=0.8)
        ax.set_xlabel("the tutor's own mean return (100 episodes, 95% CI)")
        ax.set_ylabel(f"CT-DQN's {heads[metric]} minus DQN's (Welch 95% CI)")
        ax.set_title(f"gain in {heads[metric]} (omega = 0.05, S = 3, E = 1000)", fontsize=9)
    fig.tight_layout()
    fig.savefig(output, dpi=110)
    plt.close(fig)


def render(output: Path) -> str:
    alone, sessions, prov = collect()
    table = gains(alone, sessions)
    table.to_csv(output.parent / "table.csv", index=False, float_format="%.6g")
    figure(table, alone, output.parent / "gain.png")
    base = sessions["dqn"]
    lines = [
        "# What tutor quality buys: CT-DQN on the lunar lander under tutors of increasing quality",
        "",
        "Built by `python results/tutor_quality.py` (`make tables`) from the committed runs; "
        "trained by `bash results/reproduce_tutor_quality.sh`. CT-DQN, omega = 0.05, S = 3, "
        "E = 1000, N = 1000, seed 0, on the fast deep engine; DQN and the thesis's tutor are "
        "Table 5.7's fast-engine rows. The tutor's return: the tutor alone, 100 episodes, root "
        "seed 0 (goal alone: its share of episodes with a return of at least 200). Learning "
        "metrics and J^pi_g: mean ± std across sessions, (n/S) where some sessions lack one. "
        "Gains are CT-DQN's mean minus DQN's, with Welch's 95% interval and p.",
        "",
        "| tutor | its own return (95% CI) | goal alone | "
        + " | ".join(h for _, h, _ in METRICS)
        + " | gain J_avg [95% CI], p | gain J^pi_g [95% CI], p |",
        "|---|---|---|" + "---|" * len(METRICS) + "---|---|",
    ]

    def cell(df, col, dec):
        m, s, n = stats.mean_std(df[col].to_numpy(float))
        if m is None:
            return f"N.A. (0/{len(df)})"
        text = f"{m:.{dec}f} ± {s:.{dec}f}" if s is not None else f"{m:.{dec}f}"
        return text + (f" ({n}/{len(df)})" if n < len(df) else "")

    def gain(name, metric):
        g = table[(table["tutor"] == name) & (table["metric"] == metric)].iloc[0]
        if pd.isna(g["gain_ci_low"]):
            return "N.A."
        return (f"{g['gain']:+.1f} [{g['gain_ci_low']:+.1f}, {g['gain_ci_high']:+.1f}], "
                f"p = {g['p_value']:.3f}")  # fmt: skip

    lines.append(
        "| DQN (no tutor) | | | " + " | ".join(cell(base, c, d) for c, _, d in METRICS) + " | | |"
    )
    for name in alone.sort_values("mean").index:
        a = alone.loc[name]
        lines.append(
            f"| {LADDER[name]} | {a['mean']:.1f} ± {a['half']:.1f} | {a['landed']:.0%} | "
            + " | ".join(cell(sessions[name], c, d) for c, _, d in METRICS)
            + f" | {gain(name, 'J_avg')} | {gain(name, 'J_greedy')} |"
        )
    lines += ["", "![gain over DQN against the tutor's return](gain.png)", "", "## Verdict", ""]
    lines.append(
        "The rule (committed in `results/tutor_quality.py`, eba7579, before the runs finished "
        "and were read): *supported* "
        "when the gains follow the tutors' order (Spearman rho = 1) and the best tutor's CT-DQN "
        "beats the worst's at p < 0.05; *contradicted* when the worst's beats the best's at "
        "p < 0.05; else *not settled*."
    )
    lines.append("")
    for metric in GAINS:
        v, why = verdict(alone, sessions, metric)
        lines.append(f"- {dict(J_avg='J_avg', J_greedy='J^pi_g')[metric]}: **{v}** ({why}).")
    lines += ["", "## Runs", "", "| run | commit |", "|---|---|"]
    lines += [f"| `{r.run}` | {r.commit} |" for r in prov.itertuples()]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", type=Path, default=DIR / "README.md")
    args = ap.parse_args(argv)
    text = render(args.output)
    args.output.write_text(text)
    print(f"wrote {args.output}", file=sys.stderr)


if __name__ == "__main__":
    main()
