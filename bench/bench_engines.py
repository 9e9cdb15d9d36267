"""Benchmark: environment steps per second of the fast and gym engines, side by side.

    python bench/bench_engines.py [--repeats 5] [--fast-episodes 500] [--gym-episodes 10]
                                  [--no-full-row]

Both engines run the same session (pCTQL, omega = 0.01, reward 3.8, N = 400) on one core in
this process, alternating, several repeats; the median steps per second of each and their
ratio are printed. Then one full-scale Table 5.1 row (QL, S = 10, E = 10,000, N = 400, all
cores) runs through the CLI in a subprocess, and its wall time and peak memory are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ctrl_bench import compose
from ctrl_bench.agents import tabular as tab
from ctrl_bench.run import RunSpec, TabularAgent, run_session
from ctrl_bench.run.provenance import machine
from ctrl_bench.scenarios.pendulum import Pendulum
from ctrl_bench.tutors import TutorSpec

ROOT = Path(__file__).resolve().parent.parent


def spec(engine: str, episodes: int) -> RunSpec:
    return RunSpec(
        scenario=Pendulum.from_config(compose(["env=pendulum"], validate=False)),
        agent=TabularAgent(
            "pctql",
            alpha=0.8,
            gamma=0.99,
            epsilon=0.05,
            epsilon_c=0.05,
            omega=0.01,
            rule=tab.PCTQL,
        ),
        algorithm="ctrl_bench.agents.catalog.PCTQL",
        tutor=TutorSpec("ctrl_bench.scenarios.pendulum.PolePlacementTutor", {"K": [5.83, 1.83]}),
        sessions=1,
        episodes=episodes,
        steps=400,
        seed=0,
        engine=engine,
        jobs=1,
    )


def steps_per_second(engine: str, episodes: int) -> float:
    s = spec(engine, episodes)
    t0 = time.perf_counter()
    run_session(s, 0, np.random.SeedSequence(0))
    return episodes * s.steps / (time.perf_counter() - t0)


def full_row(tmp: Path) -> dict:
    out = tmp / "row"
    cmd = [
        sys.executable,
        "-m",
        "ctrl_bench.cli",
        "run",
        "experiment=table5_1",
        "row=ql",
        "hydra.mode=RUN",
        f"out={out}",
    ]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    # ru_maxrss of the waited-for children: the largest single process (KiB on Linux)
    peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    run = json.loads((out / "run.json").read_text())
    return {"wall_s": wall, "run_wall_s": run["wall_seconds"], "peak_rss_mib": peak_kib / 1024}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fast-episodes", type=int, default=500)
    ap.add_argument("--gym-episodes", type=int, default=10)
    ap.add_argument("--no-full-row", action="store_true")
    args = ap.parse_args()

    print(f"machine: {machine()['cpu']}, {os.cpu_count()} cores")
    steps_per_second("fast", 2)  # compile / load the numba cache outside the timing
    steps_per_second("gym", 1)
    fast, gym = [], []
    for _ in range(args.repeats):
        fast.append(steps_per_second("fast", args.fast_episodes))
        gym.append(steps_per_second("gym", args.gym_episodes))
    f, g = statistics.median(fast), statistics.median(gym)
    print(f"engine steps/s, one core, median of {args.repeats} (pCTQL, N = 400):")
    print(f"  fast {f:,.0f}   (runs: {', '.join(f'{x:,.0f}' for x in fast)})")
    print(f"  gym  {g:,.0f}   (runs: {', '.join(f'{x:,.0f}' for x in gym)})")
    print(f"  ratio fast/gym: {f / g:.0f}x")
    if not args.no_full_row:
        with tempfile.TemporaryDirectory() as tmp:
            r = full_row(Path(tmp))
        print("full-scale Table 5.1 row (QL, S = 10, E = 10,000, N = 400, all cores):")
        print(
            f"  wall {r['wall_s']:.1f} s (run.json: {r['run_wall_s']:.1f} s), "
            f"peak RSS of one process {r['peak_rss_mib']:.0f} MiB"
        )


if __name__ == "__main__":
    main()
