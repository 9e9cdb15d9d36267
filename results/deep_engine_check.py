"""The fast deep engine against the reference: the deep pendulum at E = 100 on both engines.

    python results/deep_engine_check.py --runs results/deep/engine_check/runs \
        --output results/deep/engine_check.md

Reads the two runs (``gym``: stable-baselines3, the reference; ``fast``: sessions in lockstep)
and, per metric (E_t, J_avg, J^pi_g), gives both means and stds, Welch's p and the 95% Welch
interval of fast - gym, and whether the check holds: p > 0.05 and the interval inside +-10%
of the reference's mean. Once on the first 10 sessions (S = 10: the same seeds as a run of 10)
and once on all of them; with the smallest S at which two engines of equal means and the
measured spreads would give an interval that narrow.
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


def table(ref: dict, fast: dict, n: int | None) -> tuple[list[str], list[bool]]:
    lines = [
        "| metric | gym (reference) | fast | n (gym, fast) | Welch p | 95% interval of fast - gym "
        "| +-10% of the reference | holds | S for a +-10% interval |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    verdicts = []
    for key, name in METRICS:
        a, b = fast[key][:n], ref[key][:n]
        a, b = a[~np.isnan(a)], b[~np.isnan(b)]
        p = float(st.ttest_ind(a, b, equal_var=False).pvalue)
        ci = stats.welch_ci(a, b)
        tol = 0.1 * abs(b.mean())
        ok = p > 0.05 and ci is not None and -tol <= ci[0] and ci[1] <= tol
        verdicts.append(ok)
        # equal means, these spreads: the smallest S per engine whose interval is within tol
        sd = np.sqrt((a.var(ddof=1) + b.var(ddof=1)) / 2)
        need = next(
            (
                s
                for s in range(2, 100_000)
                if st.t.ppf(0.975, 2 * s - 2) * sd * np.sqrt(2 / s) <= tol
            ),
            None,
        )
        lines.append(
            f"| {name} | {b.mean():.1f} ± {b.std(ddof=1):.1f} | {a.mean():.1f} ± "
            f"{a.std(ddof=1):.1f} | {b.size}, {a.size} | {p:.2f} | [{ci[0]:+.1f}, {ci[1]:+.1f}] "
            f"| ±{tol:.1f} | {'yes' if ok else 'no'} | {need} |"
        )
    return lines, verdicts


def render(root: Path) -> str:
    import json

    runs = {r.config["engine"]: r for r in find_runs(root)}
    if set(runs) != {"gym", "fast"}:
        sys.exit(f"{root}: needs one run per engine (gym, fast); found {sorted(runs)}")
    ref, fast = per_session(runs["gym"]), per_session(runs["fast"])
    cfg = runs["gym"].config
    s_all = int(cfg["sessions"])
    lines = [
        "# The fast deep engine against the reference (deep pendulum, statistical check)",
        "",
        f"{cfg['algo']['name'].upper()} on the pendulum, reward (3.9), S = {s_all}, "
        f"E = {cfg['episodes']}, N = {cfg['steps']}, root seed {cfg['seed']} on both engines "
        "(the sessions' seeds are the same; the engines draw from them differently, so the "
        "check is statistical). Reference: `engine=gym` (stable-baselines3's DQN); fast: "
        "`engine=fast` (sessions in lockstep). Welch's test and its 95% interval of fast - gym; "
        "the check holds when p > 0.05 and the interval lies inside +-10% of the reference's "
        "mean. The last column: the sessions per engine at which two engines of equal means "
        "and these spreads would give a 95% interval within +-10% (below it, the check cannot "
        "hold whatever the engines). Built by `python results/deep_engine_check.py` from "
        "`engine_check/runs/`.",
    ]
    for n, title in ((10, "S = 10: sessions 0-9 (the seeds of a run of 10)"),
                     (None, f"S = {s_all}: every session")):  # fmt: skip
        if n is not None and n >= s_all:
            continue
        body, verdicts = table(ref, fast, n)
        lines += ["", f"## {title}", "", *body, "",
                  f"The check holds for {sum(verdicts)} of {len(verdicts)} metrics."]  # fmt: skip
    secs = {k: json.loads((r.path / "run.json").read_text()).get("wall_seconds")
            for k, r in runs.items()}  # fmt: skip
    lines += [
        "",
        f"Wall time on this machine's 2 cores: gym {secs['gym']:.0f} s, fast {secs['fast']:.0f} s "
        "(each run's `run.json`).",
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
