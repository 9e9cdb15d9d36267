"""Benchmark: Table 6.2's three scenarios at 10,000 samples each, through the command line.

    python bench/bench_epidemic.py [--repeats 3]

``ctrl-bench run experiment=table6_2`` (regional, national and lockdown, 10,000 samples each,
2 sessions per scenario, the joblib launcher's jobs side by side) in a fresh process, timed
from start to end, several repeats; the median wall time is printed (the target: under 60 s on
a 2-core machine).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ctrl_bench.run.provenance import machine

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {machine()['cpu']}, {os.cpu_count()} cores")
    walls = []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "ctrl_bench.cli", "run", "experiment=table6_2",
                   f"out={tmp}/t"]  # fmt: skip
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            walls.append(time.perf_counter() - t0)
            if proc.returncode != 0:
                raise SystemExit(proc.stderr)
    print(f"experiment=table6_2 (3 scenarios x 10,000 samples), wall seconds, median of "
          f"{args.repeats}: {statistics.median(walls):.1f} (runs: "
          f"{', '.join(f'{w:.1f}' for w in walls)})")  # fmt: skip


if __name__ == "__main__":
    main()
