"""The fast deep engine against the reference: the deep pendulum at S = 10, E = 100 on both.

    python results/deep_engine_check.py --runs results/deep/engine_check/runs \
        --output results/deep/engine_check.md

Reads the two runs (``gym``: stable-baselines3, the reference; ``fast``: sessions in lockstep)
and, per metric (E_t, J_avg, J^pi_g), gives both means and stds, Welch's p and the 95% Welch
interval of fast - gym, and whether the check of the issue holds: p > 0.05 and the interval
inside +-10% of the reference's mean.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy import stats as st

from ctrl_bench import metrics, stats
from ctrl_bench.results import find_runs

METRICS = (("E_t", "E_t"), ("J_avg", "J_avg"), ("J_greedy", "J^pi_g"))


def per_session(run) -> dict[str, np.ndarray]:
    out = {"E_t": [], "J_avg": []}
    for _, ep in run.episodes.groupby("session", sort=True):
        m = metrics.learning_metrics(ep["return"].to_numpy(), ep["goal"].to_numpy(dtype=bool))
        out["E_t"].append(np.nan if m["E_t"] is None else float(m["E_t"]))
        out["J_avg"].append(float(m["J_avg"]))
    out["J_greedy"] = run.control.sort_values("session")["J_greedy"].to_numpy(dtype=float)
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}


def render(root: Path) -> str:
    runs = {r.config["engine"]: r for r in find_runs(root)}
    if set(runs) != {"gym", "fast"}:
        sys.exit(f"{root}: needs one run per engine (gym, fast); found {sorted(runs)}")
    ref, fast = per_session(runs["gym"]), per_session(runs["fast"])
    cfg = runs["gym"].config
    lines = [
        "# The fast deep engine against the reference (deep pendulum, statistical check)",
        "",
        f"{cfg['algo']['name'].upper()} on the pendulum, reward (3.9), S = {cfg['sessions']}, "
        f"E = {cfg['episodes']}, N = {cfg['steps']}, root seed {cfg['seed']} on both engines "
        "(the sessions' seeds are the same; the engines draw from them differently, so the "
        "check is statistical). Reference: `engine=gym` (stable-baselines3's DQN); fast: "
        "`engine=fast` (sessions in lockstep). Welch's test and its 95% interval of fast - gym; "
        "the check holds when p > 0.05 and the interval lies inside +-10% of the reference's "
        "mean. Built by `python results/deep_engine_check.py` from `engine_check/runs/`.",
        "",
        "| metric | gym (reference) | fast | n (gym, fast) | Welch p | 95% interval of fast - gym "
        "| +-10% of the reference | holds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    verdicts = []
    for key, name in METRICS:
        a, b = fast[key], ref[key]
        a, b = a[~np.isnan(a)], b[~np.isnan(b)]
        p = float(st.ttest_ind(a, b, equal_var=False).pvalue)
        ci = stats.welch_ci(a, b)
        tol = 0.1 * abs(b.mean())
        ok = p > 0.05 and ci is not None and -tol <= ci[0] and ci[1] <= tol
        verdicts.append(ok)
        lines.append(
            f"| {name} | {b.mean():.1f} ± {b.std(ddof=1):.1f} | {a.mean():.1f} ± "
            f"{a.std(ddof=1):.1f} | {b.size}, {a.size} | {p:.2f} | [{ci[0]:+.1f}, {ci[1]:+.1f}] "
            f"| ±{tol:.1f} | {'yes' if ok else 'no'} |"
        )
    walls = {k: r.path / "run.json" for k, r in runs.items()}
    import json

    secs = {k: json.loads(p.read_text()).get("wall_seconds") for k, p in walls.items()}
    lines += [
        "",
        f"The check holds for {sum(verdicts)} of {len(verdicts)} metrics. Wall time on this "
        f"machine's 2 cores: gym {secs['gym']:.0f} s, fast {secs['fast']:.0f} s (each run's "
        "`run.json`).",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True)
    ap.add_argument("--output", type=Path, default=None)
    a = ap.parse_args()
    text = render(a.runs)
    if a.output:
        a.output.write_text(text)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main()
