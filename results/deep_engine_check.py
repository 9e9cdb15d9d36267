"""The fast deep engine against the reference: the deep pendulum at E = 100 on both engines.

    python results/deep_engine_check.py --runs results/deep/engine_check/runs \
        [--runs results/deep/engine_check/runs_seed21 ...] --output results/deep/engine_check.md

Each ``--runs`` folder holds one run per engine (``gym``: stable-baselines3, the reference;
``fast``: sessions in lockstep), all with one root seed; further folders add sessions of other
root seeds. Per metric (E_t, J_avg, J^pi_g): both means and stds, Welch's p and the 95% Welch
interval of fast - gym, and whether the check holds: p > 0.05 and the interval inside +-10%
of the reference's mean. On the first 10 sessions of the first folder (S = 10: the seeds of a
run of 10), on the first folder whole, and on all folders pooled; with the smallest S at which
two engines of equal means and the measured spreads would give an interval that narrow. With
several folders, the check itself at S = 10 is measured: how often it holds between disjoint
groups of 10 sessions of one engine (the reference against itself) and of the two. Then,
on the pooled sessions, a reading the mean cannot give where a few sessions fail: the medians,
the bootstrap interval of their difference against +-10% of the reference's median, and the
sessions whose greedy policy fails (J^pi_g below -1000: it never holds the pendulum up).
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
FAILED = -1000.0  # J^pi_g below this: the greedy policy never holds the pendulum up (a session
# that does scores about -350 at E = 100)


def per_session(run) -> dict[str, np.ndarray]:
    out = {"E_t": [], "J_avg": []}
    for _, ep in run.episodes.groupby("session", sort=True):
        m = metrics.learning_metrics(ep["return"].to_numpy(), ep["goal"].to_numpy(dtype=bool))
        out["E_t"].append(np.nan if m["E_t"] is None else float(m["E_t"]))
        out["J_avg"].append(float(m["J_avg"]))
    out["J_greedy"] = run.control.sort_values("session")["J_greedy"].to_numpy(dtype=float)
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}


def check(a: np.ndarray, b: np.ndarray) -> tuple:
    """The issue's check of a against the reference b (no NaN in either): (Welch p, the 95%
    Welch interval of mean(a) - mean(b), +-10% of b's mean, whether p > 0.05 and the interval
    lies within that). With fewer than two values on a side p is NaN and the check fails."""
    p = float(st.ttest_ind(a, b, equal_var=False).pvalue)
    ci = stats.welch_ci(a, b)
    tol = 0.1 * abs(b.mean())
    return p, ci, tol, bool(p > 0.05 and ci is not None and -tol <= ci[0] and ci[1] <= tol)


def groups(d: dict, size: int) -> list[dict]:
    """Consecutive, disjoint groups of ``size`` sessions (a remainder is left out)."""
    n = len(d["J_avg"]) // size
    return [{k: v[i * size : (i + 1) * size] for k, v in d.items()} for i in range(n)]


def calibration(ref_parts: list[dict], fast_parts: list[dict], size: int = 10) -> list[str]:
    """How often the check holds at S = ``size`` between disjoint groups of sessions: the
    reference against itself, the fast engine against itself, and fast against the
    reference. Every ordered pair of distinct groups counts once, its second group as the
    reference; the pairs share groups, so these are rates, not independent trials."""
    ref_g = [g for d in ref_parts for g in groups(d, size)]
    fast_g = [g for d in fast_parts for g in groups(d, size)]
    kinds = [
        ("gym against gym", [(x, y) for i, x in enumerate(ref_g) for j, y in enumerate(ref_g)
                             if i != j]),
        ("fast against fast", [(x, y) for i, x in enumerate(fast_g)
                               for j, y in enumerate(fast_g) if i != j]),
        ("fast against gym", [(x, y) for x in fast_g for y in ref_g]),
    ]  # fmt: skip
    heads = " | ".join(f"{name}: p > 0.05, holds" for _, name in METRICS)
    lines = [
        f"| groups compared | pairs | {heads} | all three hold |",
        "|---|---|" + "---|" * (len(METRICS) + 1),
    ]
    for label, pairs in kinds:
        cells, every = [], np.ones(len(pairs), dtype=bool)
        for key, _ in METRICS:
            res = []
            for x, y in pairs:
                a, b = x[key][~np.isnan(x[key])], y[key][~np.isnan(y[key])]
                p, _, _, ok = check(a, b)
                res.append((p > 0.05, ok))
            passed_p = np.array([r[0] for r in res])
            held = np.array([r[1] for r in res])
            every &= held
            cells.append(f"{passed_p.mean():.0%}, {held.mean():.0%}")
        row = " | ".join(cells)
        lines.append(f"| {label} | {len(pairs)} | {row} | {every.mean():.0%} |")
    return lines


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
        p, ci, tol, ok = check(a, b)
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


def robust(ref: dict, fast: dict) -> list[str]:
    lines = [
        "| metric | gym median | fast median | 95% bootstrap interval of the difference of medians "
        "| +-10% of the reference's median | within |",
        "|---|---|---|---|---|---|",
    ]
    for key, name in METRICS:
        a, b = fast[key][~np.isnan(fast[key])], ref[key][~np.isnan(ref[key])]
        ci = stats._bootstrap(
            lambda x, y, axis=-1: np.median(x, axis=axis) - np.median(y, axis=axis), (a, b)
        )
        tol = 0.1 * abs(float(np.median(b)))
        ok = ci is not None and -tol <= ci[0] and ci[1] <= tol
        lines.append(
            f"| {name} | {np.median(b):.1f} | {np.median(a):.1f} | [{ci[0]:+.1f}, {ci[1]:+.1f}] "
            f"| ±{tol:.1f} | {'yes' if ok else 'no'} |"
        )
    fa, fb = (int((d["J_greedy"] < FAILED).sum()) for d in (fast, ref))
    na, nb = fast["J_greedy"].size, ref["J_greedy"].size
    p = st.fisher_exact([[fa, na - fa], [fb, nb - fb]]).pvalue
    lines += [
        "",
        f"Greedy policies that fail (J^pi_g < {FAILED:.0f}): gym {fb} of {nb}, fast {fa} of {na} "
        f"(Fisher's exact p = {p:.2f}).",
    ]
    return lines


def _pool(runs: list) -> dict[str, np.ndarray]:
    parts = [per_session(r) for r in runs]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def render(roots: list[Path]) -> str:
    import json

    by_root = []
    for root in roots:
        runs = {r.config["engine"]: r for r in find_runs(root)}
        if set(runs) != {"gym", "fast"} or len(list(find_runs(root))) != 2:
            sys.exit(f"{root}: needs one run per engine (gym, fast); found {sorted(runs)}")
        by_root.append(runs)
    first = by_root[0]
    ref, fast = per_session(first["gym"]), per_session(first["fast"])
    cfg = first["gym"].config
    s_first = int(cfg["sessions"])
    seeds = [int(r["gym"].config["seed"]) for r in by_root]
    s_all = sum(int(r["gym"].config["sessions"]) for r in by_root)
    lines = [
        "# The fast deep engine against the reference (deep pendulum, statistical check)",
        "",
        f"{cfg['algo']['name'].upper()} on the pendulum, reward (3.9), E = {cfg['episodes']}, "
        f"N = {cfg['steps']}; S = {s_all} per engine from root seeds "
        f"{', '.join(str(x) for x in seeds)} (the same seeds on both engines; the engines draw "
        "from them differently, so the check is statistical). Reference: `engine=gym` "
        "(stable-baselines3's DQN); fast: `engine=fast` (sessions in lockstep). Welch's test "
        "and its 95% interval of fast - gym; the check holds when p > 0.05 and the interval "
        "lies inside +-10% of the reference's mean. The last column: the sessions per engine "
        "at which two engines of equal means and these spreads would give a 95% interval within "
        "+-10% (below it, the check cannot hold whatever the engines). Built by "
        "`python results/deep_engine_check.py` from `engine_check/runs*/`.",
    ]
    views = [
        (ref, fast, 10, f"S = 10: sessions 0-9 of seed {seeds[0]} (the seeds of a run of 10)"),
        (ref, fast, None, f"S = {s_first}: every session of seed {seeds[0]}"),
    ]
    if len(by_root) > 1:
        pooled_ref = _pool([r["gym"] for r in by_root])
        pooled_fast = _pool([r["fast"] for r in by_root])
        views.append((pooled_ref, pooled_fast, None,
                      f"S = {s_all}: seeds {', '.join(str(x) for x in seeds)} pooled"))  # fmt: skip
    else:
        pooled_ref, pooled_fast = ref, fast
    for r, f, n, title in views:
        if n is not None and n >= s_first:
            continue
        body, verdicts = table(r, f, n)
        lines += ["", f"## {title}", "", *body, "",
                  f"The check holds for {sum(verdicts)} of {len(verdicts)} metrics."]  # fmt: skip
    if len(by_root) > 1:
        ref_parts = [per_session(r["gym"]) for r in by_root]
        fast_parts = [per_session(r["fast"]) for r in by_root]
        n_groups = [sum(len(groups(d, 10)) for d in parts) for parts in (ref_parts, fast_parts)]
        n_groups = str(n_groups[0]) if n_groups[0] == n_groups[1] else "{} and {}".format(*n_groups)
        lines += [
            "",
            "## The check itself at S = 10: how often it holds between groups of one engine",
            "",
            f"The sessions of each seed cut into disjoint groups of 10 ({n_groups} groups per "
            "engine), and the S = 10 check run between every ordered pair of distinct groups: "
            "the reference against itself, the fast engine against itself, and fast against "
            "the reference. A check that the reference fails against itself as often as the "
            "fast engine fails against it cannot tell the engines apart at S = 10. Each cell: "
            "the share of pairs whose Welch p > 0.05, then the share where the whole check "
            "holds (p > 0.05 and the interval within +-10%). The pairs share groups: rates, "
            "not independent trials.",
            "",
            *calibration(ref_parts, fast_parts),
        ]
    lines += [
        "",
        f"## Medians and failures (S = {s_all}; a reading beside the check, not the check)",
        "",
        *robust(pooled_ref, pooled_fast),
    ]
    walls = []
    for runs, seed in zip(by_root, seeds, strict=True):
        part = []
        for k in ("gym", "fast"):
            secs = json.loads((runs[k].path / "run.json").read_text()).get("wall_seconds")
            jobs = runs[k].config.get("jobs")
            part.append(f"{k} {secs:.0f} s" + ("" if jobs is None else f" ({jobs} process)"))
        walls.append(f"seed {seed}: {', '.join(part)}")
    lines += ["", f"Wall time on this machine's 2 cores ({'; '.join(walls)}; one process a core "
              "unless said; each run's `run.json`)."]  # fmt: skip
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, action="append", required=True,
                    help="a folder of one run per engine; repeat to pool root seeds")  # fmt: skip
    ap.add_argument("--output", type=Path, default=None)
    a = ap.parse_args()
    text = render(a.runs)
    if a.output:
        a.output.write_text(text)
    else:
        sys.stdout.write(text)


if __name__ == "__main__":
    main()
