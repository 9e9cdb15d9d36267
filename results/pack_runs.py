"""Copy finished run directories into results/, compressing the per-episode table.

    python results/pack_runs.py SRC DEST [--daily]

Every finished run directory under SRC (its run.json says so) is copied to the same relative
path under DEST, replacing an earlier copy of it (other runs already under DEST stay):
config.yaml, run.json, control.csv and tracks.csv as they are; episodes.csv, greedy.csv and
first_episode.csv gzip-compressed (6 significant digits; tables and figures are rebuilt from
this copy); the epidemic's samples.csv gzip-compressed at 10 significant digits, its daily.csv
(6 significant digits) only with --daily.
"""

import json
import shutil
import sys
from pathlib import Path

import pandas as pd


def main(src: Path, dest: Path, daily: bool = False) -> None:
    for run_json in sorted(src.rglob("run.json")):
        run = run_json.parent
        status = json.loads(run_json.read_text()).get("status", "finished")
        records = (run / "episodes.csv").exists() or (run / "samples.csv").exists()
        if status != "finished" or not records:
            print(f"{run}: not finished ({status}), not packed", file=sys.stderr)
            continue  # run.json is written when a run starts: only a finished one is packed
        out = dest / run.relative_to(src)
        if out.exists():  # a run packed before: replace it; other runs under DEST stay
            shutil.rmtree(out)
        out.mkdir(parents=True)
        for name in ("config.yaml", "run.json", "control.csv", "tracks.csv"):
            if (run / name).exists():  # tracks.csv: car racing only
                shutil.copy2(run / name, out / name)
        for name in ("episodes.csv", "greedy.csv", "first_episode.csv"):
            if not (run / name).exists():
                continue
            pd.read_csv(run / name).to_csv(
                out / f"{name}.gz",
                index=False,
                float_format="%.6g",
                compression={"method": "gzip", "compresslevel": 9, "mtime": 0},
            )
        if (run / "samples.csv").exists():  # the epidemic's Monte Carlo: per-sample metrics
            pd.read_csv(run / "samples.csv").to_csv(
                out / "samples.csv.gz",
                index=False,
                float_format="%.10g",
                compression={"method": "gzip", "compresslevel": 9, "mtime": 0},
            )  # its daily.csv (the per-day sums, about 1 MB a run compressed): with --daily
        if daily and (run / "daily.csv").exists():
            pd.read_csv(run / "daily.csv").to_csv(
                out / "daily.csv.gz",
                index=False,
                float_format="%.6g",
                compression={"method": "gzip", "compresslevel": 9, "mtime": 0},
            )
        print(out)


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--daily"]
    main(Path(args[0]), Path(args[1]), daily="--daily" in sys.argv[1:])
