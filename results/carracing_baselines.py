"""The car-racing tutor alone and the random policy on the 30 fixed evaluation tracks.

    python results/carracing_baselines.py [--out results/carracing] [--tracks 30]

Each policy drives one episode (at most 1000 steps, the agents' evaluation limit) on each
evaluation track of conf/env/carracing.yaml (seeds 1000000, 1000001, ...); the random policy
draws uniformly from the 5 actions with a fixed seed. Writes baselines.csv (one line per policy
and track) and baselines.md (means, stds, Welch's test) with the command, commit and machine.
"""

from __future__ import annotations

import argparse
import datetime as dt
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ctrl_bench import io, stats
from ctrl_bench.runner import git_commit, machine
from ctrl_bench.scenarios import carracing as cr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/carracing")
    ap.add_argument("--tracks", type=int, default=30)
    ap.add_argument("--steps", type=int, default=1000)
    args = ap.parse_args()
    commit, t0 = git_commit(), time.perf_counter()
    sc = cr.CarRacingScenario(eval_tracks=args.tracks, eval_steps=args.steps)
    env = sc.make_deep_env(args.steps)
    rng = np.random.default_rng(0)
    policies = {
        "tutor": sc.make_tutor(),
        "random": lambda obs: int(rng.integers(cr.N_ACTIONS)),
    }
    rows = []
    for track in sc.track_seeds():
        for name, policy in policies.items():
            ret, n = cr.evaluate_track(env, None, track, args.steps, policy)
            rows.append({"policy": name, "seed": track, "return": ret, "length": n})
            print(f"track {track}: {name:6s} {ret:8.1f} ({n} steps)", flush=True)
    df = pd.DataFrame(rows)
    out = Path(args.out)
    io.write_csv(out / "baselines.csv", df)
    t, r = (df.loc[df["policy"] == p, "return"] for p in ("tutor", "random"))
    mt, st, _ = stats.mean_std(t)
    mr, sr, _ = stats.mean_std(r)
    p = stats.welch_p(t, r)
    better = int((t.to_numpy() > r.to_numpy()).sum())
    last = sc.eval_seed + args.tracks - 1
    m = machine()
    text = f"""# Car racing: the tutor alone against the random policy

On the {args.tracks} fixed evaluation tracks (seeds {sc.eval_seed}-{last}),
one episode of at most {args.steps} steps each; per-track returns in `baselines.csv`.

| Policy | J (mean ± std over tracks) |
|---|---|
| Tutor alone (5.4.4) | {mt:.1f} ± {st:.1f} |
| Random (uniform over the 5 actions) | {mr:.1f} ± {sr:.1f} |

Welch's t-test, tutor vs random: p = {p:.2g}; the tutor scores higher on {better} of
{args.tracks} tracks.

- command: `{" ".join(["python", *sys.argv])}`
- commit: {commit}
- machine: {m["cpu"]}, {m["cpu_count"]} cores, {m["platform"]}, python
  {platform.python_version()}; other experiments ran beside it (the time is not a benchmark)
- finished: {dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")},
  {time.perf_counter() - t0:.0f} s
"""
    io.write_text(out / "baselines.md", text)
    print(text)


if __name__ == "__main__":
    main()
