"""Benchmark two revisions side by side: the fast tabular engine and CT-DQN's overhead.

    python bench/compare_revisions.py BEFORE [--after WORKTREE] [--repeats 5] [--lockstep]

BEFORE (a commit) is checked out into a temporary git worktree; each revision runs its own
``bench/bench_engines.py`` (one repeat, no full-scale row) and ``bench/bench_ctdqn.py`` (one
repeat) in a fresh process, the two revisions alternating, ``--repeats`` times, so both see
the same machine load. Printed: the median fast-engine steps per second of each and their
ratio, and the median CT-DQN (omega = 0.05) overhead against stock DQN of each; with
``--lockstep`` also the fast deep engine's updates a second (``bench/bench_deep_engine.py``,
S = 12, all live). The current
checkout (or ``--after``) is the other revision.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FAST = re.compile(r"^\s*fast ([\d,]+)", re.M)
OVERHEAD = re.compile(r"CT-DQN, omega = 0\.05\s+(\d+)\s+overhead ([+-][\d.]+)%")
LOCKSTEP = re.compile(r"fast, S = 12, all live\s+(\d+)")


def _run(tree: Path, script: str, *args: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.run(
        [sys.executable, str(tree / "bench" / script), *args],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: {script} failed:\n{proc.stderr}")
    return proc.stdout


def measure(tree: Path, episodes: int, steps: int, lockstep: bool = False) -> dict:
    engines = _run(tree, "bench_engines.py", "--repeats", "1", "--fast-episodes", str(episodes),
                   "--gym-episodes", "2", "--no-full-row")  # fmt: skip
    deep = _run(tree, "bench_ctdqn.py", "--repeats", "1", "--steps", str(steps))
    fast = float(FAST.search(engines).group(1).replace(",", ""))
    m = OVERHEAD.search(deep)
    out = {"fast": fast, "ctdqn_sps": float(m.group(1)), "overhead": float(m.group(2))}
    if lockstep:  # the fast deep engine, a table's 12 sessions in one stack, all live
        text = _run(tree, "bench_deep_engine.py", "--repeats", "1", "--episodes", "2")
        out["lockstep"] = float(LOCKSTEP.search(text).group(1))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", help="the commit to compare against")
    ap.add_argument("--after", type=Path, default=ROOT, help="the other tree (this checkout)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fast-episodes", type=int, default=500)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--lockstep", action="store_true", help="the fast deep engine too (S = 12)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        before = Path(tmp) / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q",
                        str(before), args.before], check=True)  # fmt: skip
        try:
            runs = {"before": [], "after": []}
            for i in range(args.repeats):
                for name, tree in (("before", before), ("after", args.after)):
                    runs[name].append(measure(tree, args.fast_episodes, args.steps, args.lockstep))
                    print(f"repeat {i + 1} {name}: {runs[name][-1]}", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(before)], check=False)  # fmt: skip
    med = {n: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for n, rs in runs.items()}
    b, a = med["before"], med["after"]
    print(f"medians of {args.repeats} alternating repeats ({args.before} vs {args.after}):")
    print(f"  fast engine steps/s: before {b['fast']:,.0f}, after {a['fast']:,.0f}, "
          f"after/before {a['fast'] / b['fast']:.3f}")  # fmt: skip
    print(f"  CT-DQN (omega 0.05) overhead vs DQN: before {b['overhead']:+.1f}%, "
          f"after {a['overhead']:+.1f}%; steps/s after/before "
          f"{a['ctdqn_sps'] / b['ctdqn_sps']:.3f}")  # fmt: skip
    if args.lockstep:
        print(
            f"  fast deep engine, S = 12 all live, updates/s: before {b['lockstep']:,.0f}, "
            f"after {a['lockstep']:,.0f}, after/before {a['lockstep'] / b['lockstep']:.3f}"
        )


if __name__ == "__main__":
    main()
