"""The verdict of results/beyond/tuned/RULES.md section 4 from the study table's tidy CSV.

    python results/beyond/tuned/verdict.py [--output results/beyond/tuned/VERDICT.md]

Reads ``table.csv`` (``ctrl-bench table study --runs results/beyond/tuned/runs --baseline dqn
--format csv``) and each rerun's ``config.yaml`` (the tuned settings).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd
import yaml

HERE = Path(__file__).resolve().parent


def verdict(lo_w: float, hi_w: float, lo_b: float, hi_b: float) -> str:
    """Section 4's rule on Welch's and the bootstrap interval of CT-DQN - DQN."""
    if lo_w > 0 and lo_b > 0:
        return "the gain survives"
    if hi_w < 0 and hi_b < 0:
        return "the gain reverses"
    return "inconclusive"


def settings(run: Path) -> str:
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    a = cfg["algo"]
    keys = [f"learning rate {a['learning_rate']:.3g}", f"epsilon {a['epsilon']:.3g}"]
    if a["name"] == "ctdqn":
        keys.insert(0, f"omega {cfg['omega']:.3g}")
    return ", ".join(keys)


def main(output: Path) -> None:
    t = pd.read_csv(HERE / "table.csv")
    j = t[(t["metric"] == "J_avg") & (t["algorithm"] == "ctdqn")].iloc[0]
    base = t[(t["metric"] == "J_avg") & (t["algorithm"] == "dqn")].iloc[0]
    v = verdict(j["welch_ci_low"], j["welch_ci_high"], j["diff_ci_low"], j["diff_ci_high"])
    lines = [
        "# Does CT-DQN's gain survive equal tuning? The verdict",
        "",
        "Rules: `RULES.md` (committed before the runs). Table: `table.md`. Each agent searched "
        "with 16 trials of S = 2 on CartPole-v1 (the LQR tutor), its best setting rerun at "
        "S = 10 with fresh seeds (seed 2026).",
        "",
        "| agent | tuned setting | J_avg, mean ± std (S) |",
        "|---|---|---|",
        f"| DQN | {settings(HERE / 'runs' / 'dqn')} | {base['mean']:.1f} ± {base['std']:.1f} "
        f"({int(base['n'])}) |",
        f"| CT-DQN | {settings(HERE / 'runs' / 'ctdqn')} | {j['mean']:.1f} ± {j['std']:.1f} "
        f"({int(j['n'])}) |",
        "",
        f"CT-DQN - DQN, J_avg: {j['diff']:.1f}, Welch's 95% interval [{j['welch_ci_low']:.1f}, "
        f"{j['welch_ci_high']:.1f}], bootstrap 95% interval [{j['diff_ci_low']:.1f}, "
        f"{j['diff_ci_high']:.1f}], p = {j['p_value']:.3g}.",
        "",
        f"**Verdict: {v}.**",
    ]
    output.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--output", type=Path, default=HERE / "VERDICT.md")
    main(ap.parse_args().output)
