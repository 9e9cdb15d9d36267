"""The herding search of results/herding/calibration/PROTOCOL.md: stage 1, stage 2, the report.

    python results/herding_search.py run --stage 1 [--jobs N]
    python results/herding_search.py run --stage 2 [--jobs N]
    python results/herding_search.py render --output results/herding/calibration/search.md

Each stage appends one row per (setting, algo, session) to its CSV under
``results/herding/calibration/`` as soon as the session ends, so an interrupted stage resumes
where it stopped; provenance (command, commit, machine, wall time) goes beside it as ``.json``.
Stage 2 reads stage 1's CSV and takes the settings the protocol passes on. Nothing here
chooses a setting: the four claims, judged as the protocol says, do.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench import calibrate
from ctrl_bench.run.records import GOAL, N_OUT

ROOT = Path(__file__).resolve().parent
DIR = ROOT / "herding" / "calibration"
S = 3
SEEDS = {1: 11, 2: 12}
AXES = {  # the protocol's open parameters, today's default first
    "env.beta_max": [1.0, 0.5, 2.0],
    "env.redraw_every": [1.0, 0.1],
    "env.target_radius": [15.0, 10.0, 25.0],
    "tutor.K": [[1.1], [1.5], [2.0]],
    "env.mu": [1.0, 0.5, 2.0],
}
ALGOS = {1: {"tutor": 1, "ctql": 1}, 2: {"ctql": 200, "ql": 5000}}  # algo: E
STAGE2_MAX = 10
FIRST_FLOOR = 30.0  # s: claim 4's "much slower" first episode
GREEDY_CEIL = 10.0  # s: claim 4's trained CTQL
COLUMNS = ["point", "algo", "session", "seed", "episodes", "k_s", "settling_greedy",
           "goal_first", "settling_first"]  # fmt: skip


def grid() -> dict:
    return {"learning": {}, "structural": AXES, "tie": {}}


def settings() -> list[dict]:
    return calibrate.points(grid())


def ql_key(point: dict) -> str:
    """QL never asks the tutor: settings that differ only in tutor.K train the same QL."""
    return calibrate.point_id({k: v for k, v in point.items() if k != "tutor.K"})


def _train(task) -> dict:
    from ctrl_bench.run import run_session, session_seeds

    pid, algo, s, spec = task
    raw = run_session(spec, s, session_seeds(spec.seed, spec.sessions)[s])
    out = raw["out"]
    k_s = raw["control"][0]
    dt = float(spec.scenario.env["dt"])
    return {
        "point": pid, "algo": algo, "session": s, "seed": spec.seed, "episodes": spec.episodes,
        "k_s": None if np.isnan(k_s) else int(k_s),
        "settling_greedy": None if np.isnan(k_s) else float(k_s) * dt,
        "goal_first": int(out[0, GOAL]),
        "settling_first": None if np.isnan(out[0, N_OUT]) else float(out[0, N_OUT]),
    }  # fmt: skip


def stage2_settings(stage1: pd.DataFrame) -> list[str]:
    """Stage 1's passes (claims 1 and 3), longest mean CTQL first-episode settling first."""
    v = verdicts_stage1(stage1)
    passed = v[v["claim1"] & v["claim3"]].sort_values(
        ["ctql_first_mean", "point"], ascending=[False, True], kind="stable"
    )
    return list(passed["point"].head(STAGE2_MAX))


def verdicts_stage1(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for pid, g in df.groupby("point", sort=False):
        tut, ct = g[g["algo"] == "tutor"], g[g["algo"] == "ctql"]
        rows.append(
            {
                "point": pid,
                "tutor_reached": int(tut["k_s"].notna().sum()),
                "ctql_first_goal": int(ct["goal_first"].sum()),
                "ctql_first_mean": float(ct["settling_first"].mean()),
                "claim1": bool(len(tut) == S and tut["k_s"].isna().all()),
                "claim3": bool(len(ct) == S and ct["goal_first"].sum() >= 2),
            }
        )
    return pd.DataFrame(rows)


def verdicts_stage2(df: pd.DataFrame, stage1: pd.DataFrame) -> pd.DataFrame:
    by_point = {calibrate.point_id(p): p for p in settings()}
    ql = df[df["algo"] == "ql"]
    v1 = verdicts_stage1(stage1).set_index("point")
    rows = []
    for pid in stage2_settings(stage1):
        ct = df[(df["algo"] == "ctql") & (df["point"] == pid)]
        q = ql[ql["point"] == ql_key(by_point[pid])]
        fast = ct[ct["settling_greedy"] < GREEDY_CEIL]
        # a first episode that never settled took the whole episode: longer than the floor
        slow_first = fast["settling_first"].isna() | (fast["settling_first"] >= FIRST_FLOOR)
        done = len(ct) == S and len(q) == S
        rows.append(
            {
                "point": pid,
                "done": done,
                "claim1": bool(v1.loc[pid, "claim1"]),
                "claim3": bool(v1.loc[pid, "claim3"]),
                "ql_reached": int(q["k_s"].notna().sum()),
                "ctql_fast": int(len(fast)),
                "ctql_fast_slow_first": int(slow_first.sum()),
                "claim2": bool(done and q["k_s"].isna().sum() >= 2),
                "claim4": bool(done and slow_first.sum() >= 2),
            }
        )
    out = pd.DataFrame(rows)
    if len(out):
        out["all_four"] = out[["claim1", "claim2", "claim3", "claim4"]].all(axis=1)
    return out


def tasks_for(stage: int) -> list[tuple]:
    from ctrl_bench.config import build_spec

    seed = SEEDS[stage]
    pts = settings()
    if stage == 2:
        keep = set(stage2_settings(read(1)))
        pts = [p for p in pts if calibrate.point_id(p) in keep]
    bases = calibrate.base_configs(
        {"base": {a: ["env=herding", f"algo={a}"] for a in ALGOS[stage]}}
    )
    tasks, seen = [], set()
    for p in pts:
        for algo, episodes in ALGOS[stage].items():
            pid = ql_key(p) if algo == "ql" else calibrate.point_id(p)
            if (pid, algo) in seen:
                continue
            seen.add((pid, algo))
            cfg = calibrate.config_for(bases[algo], grid(), p, S, seed, episodes)
            spec = build_spec(cfg)
            tasks += [(pid, algo, s, spec) for s in range(S)]
    return tasks


def path(stage: int) -> Path:
    return DIR / f"stage{stage}.csv"


def read(stage: int) -> pd.DataFrame:
    p = path(stage)
    if not p.exists():
        sys.exit(f"{p}: not run yet (python results/herding_search.py run --stage {stage})")
    return pd.read_csv(p)


def run(stage: int, jobs: int | None) -> None:
    from ctrl_bench.run.pool import usable_cores
    from ctrl_bench.run.provenance import git_commit, machine, package_versions

    out = path(stage)
    done = set()
    if out.exists():
        old = pd.read_csv(out)
        done = set(zip(old["point"], old["algo"], old["session"], strict=True))
    todo = [t for t in tasks_for(stage) if (t[0], t[1], t[2]) not in done]
    # the longest first (QL's 5000 episodes), so that the pool's tail is short
    todo.sort(key=lambda t: -t[3].episodes)
    started, t0, commit = time.strftime("%Y-%m-%dT%H:%M:%S%z"), time.perf_counter(), git_commit()
    n_jobs = jobs or usable_cores()
    print(f"stage {stage}: {len(todo)} sessions to run, {len(done)} done", file=sys.stderr)
    with ProcessPoolExecutor(max_workers=n_jobs) as pool:
        futures = [pool.submit(_train, t) for t in todo]
        for i, f in enumerate(as_completed(futures), start=1):
            row = pd.DataFrame([f.result()], columns=COLUMNS)
            row.to_csv(out, mode="a", header=not out.exists(), index=False)
            el = time.perf_counter() - t0
            print(f"stage {stage}: {i}/{len(todo)} sessions, {el / 60:.1f} min", file=sys.stderr,
                  flush=True)  # fmt: skip
    prov = out.with_suffix(".json")
    history = json.loads(prov.read_text())["history"] if prov.exists() else []
    history.append({"command": ["python", *sys.argv], "git_commit": commit, "started": started,
                    "wall_seconds": round(time.perf_counter() - t0, 1), "sessions": len(todo),
                    "workers": n_jobs, "machine": machine(),
                    "versions": package_versions()})  # fmt: skip
    prov.write_text(json.dumps({"stage": stage, "seed": SEEDS[stage], "sessions": S,
                                "history": history}, indent=2) + "\n")  # fmt: skip


def _spread(s1: pd.DataFrame) -> str:
    """How often, and how fast, the tutor's rollout and CTQL's first episode reach the goal."""
    tut, ct = s1[s1["algo"] == "tutor"], s1[s1["algo"] == "ctql"]

    def times(v: pd.Series) -> str:
        v = v.dropna()
        return f"median {v.median():.1f} s, max {v.max():.1f} s" if len(v) else "never"

    return (
        f"Over all {len(tut)} sessions: the tutor's rollout reaches the goal and stays in "
        f"{int(tut['k_s'].notna().sum())} (settling {times(tut['settling_greedy'])}); CTQL's "
        f"first episode reaches it in {int(ct['goal_first'].sum())} "
        f"({times(ct['settling_first'])}; the thesis's takes about 68 s)."
    )


def _yes(b) -> str:
    return "yes" if b else "no"


def render() -> str:
    s1 = read(1)
    v1 = verdicts_stage1(s1)
    n = len(v1)
    lines = [
        "# Herding search: does any declared setting make the thesis's four claims hold?",
        "",
        "Protocol: `PROTOCOL.md` (declared and committed before any run). Settings: "
        f"{len(settings())} ({' x '.join(str(len(v)) for v in AXES.values())} over "
        f"{', '.join(f'`{k}`' for k in AXES)}). S = {S} sessions per (setting, algo). Built "
        "by `python results/herding_search.py render` from `stage1.csv` and `stage2.csv`.",
        "",
        f"## Stage 1: tutor alone and CTQL's first episode, seed {SEEDS[1]}, all {n} settings",
        "",
        "| claim | settings where it holds |",
        "|---|---|",
        f"| 1. the tutor alone fails (k_s N.A. in 3/3) | {int(v1['claim1'].sum())}/{n} |",
        f"| 3. CTQL's first episode reaches the goal (>= 2/3) | {int(v1['claim3'].sum())}/{n} |",
        f"| 1 and 3 | {int((v1['claim1'] & v1['claim3']).sum())}/{n} |",
        "",
        _spread(s1),
        "",
        "Per value of each parameter: settings where claim 1 / claim 3 holds.",
        "",
        "| parameter | value | claim 1 | claim 3 | both |",
        "|---|---|---|---|---|",
    ]
    by_point = {calibrate.point_id(p): p for p in settings()}
    for key, values in AXES.items():
        for val in values:
            sel = v1["point"].map(lambda pid, k=key, x=val: by_point[pid][k] == x)
            g = v1[sel]
            lines.append(
                f"| `{key}` | {calibrate._text(val)} | {int(g['claim1'].sum())}/{len(g)} | "
                f"{int(g['claim3'].sum())}/{len(g)} | {int((g['claim1'] & g['claim3']).sum())}"
                f"/{len(g)} |"
            )
    passed = stage2_settings(s1)
    lines += ["", f"## Stage 2: CTQL at E = 200 and QL at E = 5000, seed {SEEDS[2]}", ""]
    if not passed:
        lines.append("No setting passed stage 1, so stage 2 had nothing to run.")
        verdict = "No declared setting makes all four claims hold: none passes stage 1."
    elif not path(2).exists():
        lines.append(f"{len(passed)} settings passed stage 1; stage 2 is not run yet.")
        verdict = "Open: stage 2 is not run yet."
    else:
        v2 = verdicts_stage2(read(2), s1)
        lines += [
            "Claims 1 and 3 from stage 1; 2 and 4 from stage 2. Claim 4 counts the sessions "
            f"whose trained greedy CTQL settles in under {GREEDY_CEIL:g} s and whose first "
            f"episode took at least {FIRST_FLOOR:g} s (or never settled).",
            "",
            "| setting | done | QL greedy reaches (of 3) | CTQL < 10 s (of 3) | of those, slow "
            "first episode | 1 | 2 | 3 | 4 | all four |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for _, r in v2.iterrows():
            lines.append(
                f"| `{r['point']}` | {_yes(r['done'])} | {r['ql_reached']} | {r['ctql_fast']} | "
                f"{r['ctql_fast_slow_first']} | {_yes(r['claim1'])} | {_yes(r['claim2'])} | "
                f"{_yes(r['claim3'])} | {_yes(r['claim4'])} | {_yes(r['all_four'])} |"
            )
        if not v2["done"].all():
            verdict = f"Open: {int((~v2['done']).sum())} stage-2 settings are not finished."
        elif v2["all_four"].any():
            verdict = "All four claims hold under: " + ", ".join(
                f"`{p}`" for p in v2.loc[v2["all_four"], "point"]
            )
        else:
            verdict = (
                "No declared setting makes all four claims hold: of the "
                f"{len(v2)} stage-2 settings, claim 2 holds in {int(v2['claim2'].sum())} and "
                f"claim 4 in {int(v2['claim4'].sum())}."
            )
    lines += ["", "## Verdict", "", verdict]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--stage", type=int, choices=(1, 2), required=True)
    r.add_argument("--jobs", type=int, default=None)
    o = sub.add_parser("render")
    o.add_argument("--output", type=Path, default=None)
    a = p.parse_args(argv)
    if a.cmd == "run":
        DIR.mkdir(parents=True, exist_ok=True)
        run(a.stage, a.jobs)
    else:
        text = render()
        if a.output:
            a.output.write_text(text)
        else:
            sys.stdout.write(text)


if __name__ == "__main__":
    main()
