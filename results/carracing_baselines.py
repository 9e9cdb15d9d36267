"""The car-racing tutor alone and the random policy on the 30 fixed evaluation tracks.

    ctrl-bench run -m env=carracing algo=tutor,random sessions=1 episodes=1 out=runs/deep/baselines
    python results/carracing_baselines.py --runs runs/deep/baselines [--out results/carracing]

The two runs are ordinary CLI runs: each policy drives one training episode (which nothing
learns from) and then one episode of at most 1000 steps (the agents' evaluation limit) on each
evaluation track of conf/env/carracing.yaml (seeds 1000000, 1000001, ...), recorded in the
run's tracks.csv. This script writes baselines.csv (one line per policy and track) and
baselines.md (means, stds, Welch's test) from them, with the runs' command, commit and machine.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd
import yaml

from ctrl_bench import io, stats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", required=True, help="the folder of the algo=tutor,random sweep")
    ap.add_argument("--out", default="results/carracing")
    args = ap.parse_args()
    rows, prov = [], {}
    configs = {
        p.parent: yaml.safe_load(p.read_text()) for p in Path(args.runs).rglob("config.yaml")
    }
    for algo in ("tutor", "random"):
        found = [d for d, c in configs.items() if c["algo"]["name"] == algo]
        if len(found) != 1 or not (found[0] / "tracks.csv").exists():
            sys.exit(f"{args.runs}: no finished algo={algo} run (the sweep in this docstring)")
        run, cfg = found[0], configs[found[0]]
        tracks = pd.read_csv(run / "tracks.csv")
        part = tracks[["seed", "return", "length"]].assign(policy=algo)
        rows += part[["policy", "seed", "return", "length"]].to_dict("records")
        prov[algo] = json.loads((run / "run.json").read_text())
    steps = int(cfg["env"]["eval_steps"])
    n_tracks = int(cfg["env"]["eval_tracks"])
    first = int(cfg["env"]["eval_seed"])
    df = pd.DataFrame(rows)
    out = Path(args.out)
    io.write_csv(out / "baselines.csv", df)
    t, r = (df.loc[df["policy"] == p, "return"] for p in ("tutor", "random"))
    mt, st, _ = stats.mean_std(t)
    mr, sr, _ = stats.mean_std(r)
    p = stats.welch_p(t, r)
    better = int((t.to_numpy() > r.to_numpy()).sum())
    last = first + n_tracks - 1
    m, when = prov["tutor"]["machine"], prov["random"]["finished"]
    commands = "; ".join(f"`{' '.join(p['command'])}`" for p in prov.values())
    text = f"""# Car racing: the tutor alone against the random policy

On the {n_tracks} fixed evaluation tracks (seeds {first}-{last}),
one episode of at most {steps} steps each; per-track returns in `baselines.csv`.

| Policy | J (mean ± std over tracks) |
|---|---|
| Tutor alone (5.4.4) | {mt:.1f} ± {st:.1f} |
| Random (uniform over the 5 actions) | {mr:.1f} ± {sr:.1f} |

Welch's t-test, tutor vs random: p = {p:.2g}; the tutor scores higher on {better} of
{n_tracks} tracks.

- runs: {commands}; this table: `{" ".join(["python", *sys.argv])}`
- commit: {prov["tutor"]["git_commit"]}
- machine: {m["cpu"]}, {m["cpu_count"]} cores, {m["platform"]}
- finished: {when}
"""
    io.write_text(out / "baselines.md", text)
    print(text)


if __name__ == "__main__":
    main()
